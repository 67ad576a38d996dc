// Anchor for the tests' precompiled header (built at the tests' optimisation level).
