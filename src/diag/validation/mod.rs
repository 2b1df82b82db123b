//! Closed-loop model validation (ch. 5–6): is the model the controller was
//! designed on still good enough for the loop?
//!
//! - [`divergence`]: the two-model divergence test of ch. 5 (Algorithms 1
//!   and 2, η and μ statistics).
//! - [`cusum`]: the lower one-sided tabular CUSUM (Eqs. 5.42–5.43).
//! - [`robust`]: on-line validation with the robust stability condition,
//!   propositions 6.4.1–6.4.3 (Eqs. 6.26, 6.32, 6.35) on sliding windows.
//! - [`fm`]: the frequency-domain modelling-error index FM (Eqs. 6.40,
//!   6.42), RMQI (Eq. 6.41) and the variance bounds of Theorems 6.2/6.3.
//! - [`loops`]: the procedure over a log: each loop of the plant file with
//!   its tags, models and controller through the chosen methods.

pub mod cusum;
pub mod divergence;
pub mod fm;
pub mod loops;
pub mod robust;
