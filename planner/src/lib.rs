//! Step 6 of DESIGN §1 (expected marginal utility per cost, baselines): built by issue #6.
