"""Running a cell: the run plan, the task reference and nominal controller, the control loop
and the PyBullet world."""
