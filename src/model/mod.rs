//! Linear models: transfer functions G(q), N(q) and C(q), state space, their
//! poles and zeros; chapter 4–7 code lands here (simulation and k-step
//! prediction, Eqs. 7.2–7.6; frequency response; identification).
//!
//! So far: [`poly`], polynomial roots and the poles and zeros the plant file
//! validation needs (stability of G, C and N, invertibility of N for the
//! predictor of Eqs. 7.3 and 7.6).
//!
//! ```
//! use forensics::model::poly;
//! // (1 − 0.5 q⁻¹): one pole at z = 0.5.
//! let p = poly::discrete_poles(&[1.0, -0.5]).unwrap();
//! assert!((p[0].re - 0.5).abs() < 1e-12);
//! ```

pub mod poly;
