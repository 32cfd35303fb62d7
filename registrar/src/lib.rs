//! Step 2 of DESIGN §1 (FPFH, 3-DOF SAC-IA and ICP against every class): built by issue #4.
