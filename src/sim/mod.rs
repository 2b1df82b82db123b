//! Closed-loop plant simulator that makes the sample logs and test data.
