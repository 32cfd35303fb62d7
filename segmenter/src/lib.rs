//! Step 1 of DESIGN §1 (table, target and obstacles, obstacle primitives): built by issue #3.
