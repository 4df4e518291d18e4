"""Control of the two arms: IK (mink), motion primitives, the wrist F/T, and the stage flags
read from the physics."""
