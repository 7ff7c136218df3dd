# robot::drive: CANopen master, CiA 402, differential drive, safety (being written)
