# robot::drive_sim: the simulated CiA 402 node (being written)
