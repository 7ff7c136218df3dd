# sim_render: scene and RGB-D renderer (being written)
