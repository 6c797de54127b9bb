"""The cell and what it describes: the cell file, the robot, the body regions, the protected
spheres. First stage of the flow cell -> model -> safety -> sim -> evidence -> report."""
