"""Walking (thesis 2.3): footsteps, ZMP reference, cart-table preview control and linear MPC,
whole-body inverse kinematics, and the ZmpPreviewPlanner system."""
