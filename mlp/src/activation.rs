//! Elementwise activations, with the backward computed from the activation's OUTPUT.
//!
//! Every derivative here can be written in terms of `y = f(x)`, so a forward cache needs to keep
//! only the post-activation values:
//!
//! | activation | `y = f(x)` | `f'(x)` from `y` |
//! | --- | --- | --- |
//! | identity | `x` | `1` |
//! | ReLU | `max(x, 0)` | `1 if y > 0 else 0` |
//! | sigmoid | `1 / (1 + e^-x)` | `y (1 - y)` |
//! | softplus (beta) | `log(1 + e^(beta x)) / beta` | `1 - e^(-beta y)` (`= sigmoid(beta x)`) |
//!
//! The softplus identity follows from `e^(beta y) = 1 + e^(beta x)`. ReLU's derivative at exactly
//! 0 is taken as 0 (as in PyTorch).

use crate::error::Error;

/// An elementwise activation function.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activation {
    /// `y = x`.
    Identity,
    /// `y = max(x, 0)`.
    Relu,
    /// `y = 1 / (1 + exp(-x))`, evaluated without overflow for any finite `x`.
    Sigmoid,
    /// `y = log(1 + exp(beta x)) / beta`, evaluated stably as
    /// `(max(z, 0) + log1p(exp(-|z|))) / beta` with `z = beta x`. `beta` must be finite and > 0;
    /// `beta = 1` is the usual softplus ([`Activation::softplus`]).
    Softplus {
        /// The sharpness `beta` (PyTorch's `nn.Softplus(beta)`).
        beta: f32,
    },
}

impl Activation {
    /// Softplus with `beta = 1`.
    pub fn softplus() -> Self {
        Activation::Softplus { beta: 1.0 }
    }

    /// Softplus with sharpness `beta`, which must be finite and > 0.
    ///
    /// ```
    /// use mlp::Activation;
    /// assert!(Activation::softplus_with_beta(2.0).is_ok());
    /// assert!(Activation::softplus_with_beta(0.0).is_err());
    /// ```
    pub fn softplus_with_beta(beta: f32) -> Result<Self, Error> {
        let a = Activation::Softplus { beta };
        a.validate()?;
        Ok(a)
    }

    /// Checks the activation's parameters (softplus `beta` finite and > 0). The slice
    /// functions ([`Activation::forward`], [`Activation::backward`], ...) and [`crate::Mlp::new`]
    /// call it; the per-value [`Activation::apply`] and [`Activation::derivative_from_output`]
    /// do not (with an invalid `beta` they return NaN).
    pub fn validate(&self) -> Result<(), Error> {
        match *self {
            Activation::Softplus { beta } if !(beta.is_finite() && beta > 0.0) => {
                Err(Error::InvalidParameter {
                    what: "softplus beta",
                    requirement: "finite and > 0",
                    value: beta as f64,
                })
            }
            _ => Ok(()),
        }
    }

    /// `f(x)` for one value.
    #[inline(always)]
    pub fn apply(&self, x: f32) -> f32 {
        match *self {
            Activation::Identity => x,
            Activation::Relu => x.max(0.0),
            Activation::Sigmoid => sigmoid(x),
            Activation::Softplus { beta } => softplus(x, beta),
        }
    }

    /// `f'(x)` computed from the output `y = f(x)`.
    #[inline(always)]
    pub fn derivative_from_output(&self, y: f32) -> f32 {
        match *self {
            Activation::Identity => 1.0,
            Activation::Relu => {
                if y > 0.0 {
                    1.0
                } else {
                    0.0
                }
            }
            Activation::Sigmoid => y * (1.0 - y),
            // 1 - exp(-beta y), accurate also for tiny y (where it is ~ beta y).
            Activation::Softplus { beta } => -(-beta * y).exp_m1(),
        }
    }

    /// Forward: `y = f(x)` elementwise, x and y of any shape. The cache for
    /// [`Activation::backward`] is `y` itself. An error if the parameters are invalid
    /// ([`Activation::validate`]).
    ///
    /// ```
    /// use mlp::Activation;
    /// assert_eq!(Activation::Relu.forward(&[-1.0, 2.0])?, vec![0.0, 2.0]);
    /// assert!(Activation::Softplus { beta: -1.0 }.forward(&[0.0]).is_err());
    /// # Ok::<(), mlp::Error>(())
    /// ```
    pub fn forward(&self, x: &[f32]) -> Result<Vec<f32>, Error> {
        let mut y = x.to_vec();
        self.forward_in_place(&mut y)?;
        Ok(y)
    }

    /// Forward in place: `x <- f(x)` (an error, and `x` unchanged, if the parameters are
    /// invalid).
    pub fn forward_in_place(&self, x: &mut [f32]) -> Result<(), Error> {
        self.validate()?;
        if *self == Activation::Identity {
            return Ok(());
        }
        for v in x.iter_mut() {
            *v = self.apply(*v);
        }
        Ok(())
    }

    /// Backward from the output: `grad_x = grad_y * f'(x)` with `f'` computed from `y = f(x)`.
    /// `y` and `grad_y` must have the same length.
    pub fn backward(&self, y: &[f32], grad_y: &[f32]) -> Result<Vec<f32>, Error> {
        let mut g = grad_y.to_vec();
        self.backward_in_place(y, &mut g)?;
        Ok(g)
    }

    /// Backward in place: `grad <- grad * f'(x)`, from the output `y = f(x)`.
    pub fn backward_in_place(&self, y: &[f32], grad: &mut [f32]) -> Result<(), Error> {
        self.validate()?;
        crate::error::check_len("activation grad", grad.len(), y.len())?;
        if *self == Activation::Identity {
            return Ok(());
        }
        for (g, &y) in grad.iter_mut().zip(y) {
            *g *= self.derivative_from_output(y);
        }
        Ok(())
    }
}

/// The logistic function, without overflow: `1 / (1 + e^-x)` for `x >= 0`, `e^x / (1 + e^x)`
/// otherwise.
#[inline(always)]
fn sigmoid(x: f32) -> f32 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

/// `log(1 + e^(beta x)) / beta`, stably.
#[inline(always)]
fn softplus(x: f32, beta: f32) -> f32 {
    let z = beta * x;
    (z.max(0.0) + (-z.abs()).exp().ln_1p()) / beta
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_at_hand_worked_points() {
        // sigmoid(0) = 1/2, sigmoid(ln 3) = 3/4; softplus(0) = ln 2.
        assert_eq!(Activation::Sigmoid.apply(0.0), 0.5);
        assert!((Activation::Sigmoid.apply(3f32.ln()) - 0.75).abs() < 1e-7);
        assert!((Activation::softplus().apply(0.0) - std::f32::consts::LN_2).abs() < 1e-7);
        // softplus with beta 2 at x = 0: ln 2 / 2.
        let sp2 = Activation::Softplus { beta: 2.0 };
        assert!((sp2.apply(0.0) - std::f32::consts::LN_2 / 2.0).abs() < 1e-7);
        // Derivatives from the outputs: sigmoid'(0) = 1/4, softplus'(0) = sigmoid(0) = 1/2.
        assert_eq!(Activation::Sigmoid.derivative_from_output(0.5), 0.25);
        let y = Activation::softplus().apply(0.0);
        assert!((Activation::softplus().derivative_from_output(y) - 0.5).abs() < 1e-6);
    }

    #[test]
    fn extreme_inputs_stay_finite() {
        for &x in &[-1e30f32, -100.0, -30.0, 30.0, 100.0, 1e30] {
            for a in [
                Activation::Sigmoid,
                Activation::softplus(),
                Activation::Relu,
            ] {
                let y = a.apply(x);
                assert!(y.is_finite(), "{a:?}({x}) = {y}");
                assert!(a.derivative_from_output(y).is_finite());
            }
        }
        assert_eq!(Activation::softplus().apply(100.0), 100.0);
        assert!(Activation::Sigmoid.apply(-100.0) < 1e-40);
    }

    #[test]
    fn softplus_beta_is_validated() {
        assert!(Activation::Softplus { beta: 0.0 }.validate().is_err());
        assert!(Activation::Softplus { beta: f32::NAN }.validate().is_err());
        assert!(Activation::Softplus { beta: 3.0 }.validate().is_ok());
        for beta in [0.0, -1.0, f32::NAN, f32::INFINITY] {
            let a = Activation::Softplus { beta };
            assert!(Activation::softplus_with_beta(beta).is_err(), "beta {beta}");
            assert!(a.forward(&[1.0]).is_err(), "forward with beta {beta}");
            assert!(
                a.backward(&[1.0], &[1.0]).is_err(),
                "backward with beta {beta}"
            );
            let mut x = [1.0f32];
            assert!(a.forward_in_place(&mut x).is_err());
            assert_eq!(x, [1.0], "unchanged on error");
        }
    }
}
