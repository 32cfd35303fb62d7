//! Steps 3–5 of DESIGN §1 (hypotheses, weights, priors, the unnormalised update): built by issue #5.
