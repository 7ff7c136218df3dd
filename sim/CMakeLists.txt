# The simulated world. sim_render: scene + RGB-D renderer; sim: robot, sensors, scenarios, simgen.
add_subdirectory(render)
