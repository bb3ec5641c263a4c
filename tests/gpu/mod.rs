//! GPU tests (to come).
