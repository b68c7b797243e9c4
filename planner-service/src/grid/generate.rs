//! Generated worlds, deterministic from a seed: the paper-sized maze and warehouse maps
//! used by benchmarks, tests and the simulator's built-in scenarios.
