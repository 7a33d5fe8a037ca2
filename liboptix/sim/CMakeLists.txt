# optix_sim: the floor simulator (issue "Floor simulator"). Sources are added by that component.
