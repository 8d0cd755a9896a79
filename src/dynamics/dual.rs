//! Forward-mode dual numbers: the averaged model's right-hand side is written once, generic over
//! [`Real`], and evaluated on `f64` for the state derivative and on [`Dual`] for the exact
//! Jacobian–vector product `J·v` (the derivative part of `f(x + ε·v)`), so that the Jacobian the
//! integrator and the small-signal analysis use is analytic, not a finite difference.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// The arithmetic the right-hand side needs.
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant.
    fn cst(x: f64) -> Self;
    /// The value (for branches: limits, deadbands).
    fn val(self) -> f64;
    /// `self` mapped through a function with value `f` and slope `df` at `self.val()`.
    fn map(self, f: f64, df: f64) -> Self;
}

impl Real for f64 {
    fn cst(x: f64) -> Self {
        x
    }
    fn val(self) -> f64 {
        self
    }
    fn map(self, f: f64, _df: f64) -> Self {
        f
    }
}

/// `v + ε·d` with `ε² = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dual {
    /// Value.
    pub v: f64,
    /// Derivative along the seed direction.
    pub d: f64,
}

impl Real for Dual {
    fn cst(x: f64) -> Self {
        Dual { v: x, d: 0.0 }
    }
    fn val(self) -> f64 {
        self.v
    }
    fn map(self, f: f64, df: f64) -> Self {
        Dual { v: f, d: df * self.d }
    }
}

impl Add for Dual {
    type Output = Dual;
    fn add(self, o: Dual) -> Dual {
        Dual {
            v: self.v + o.v,
            d: self.d + o.d,
        }
    }
}
impl Sub for Dual {
    type Output = Dual;
    fn sub(self, o: Dual) -> Dual {
        Dual {
            v: self.v - o.v,
            d: self.d - o.d,
        }
    }
}
impl Mul for Dual {
    type Output = Dual;
    fn mul(self, o: Dual) -> Dual {
        Dual {
            v: self.v * o.v,
            d: self.d * o.v + self.v * o.d,
        }
    }
}
impl Div for Dual {
    type Output = Dual;
    fn div(self, o: Dual) -> Dual {
        let q = self.v / o.v;
        Dual {
            v: q,
            d: (self.d - q * o.d) / o.v,
        }
    }
}
impl Neg for Dual {
    type Output = Dual;
    fn neg(self) -> Dual {
        Dual {
            v: -self.v,
            d: -self.d,
        }
    }
}
impl Add<f64> for Dual {
    type Output = Dual;
    fn add(self, o: f64) -> Dual {
        Dual {
            v: self.v + o,
            d: self.d,
        }
    }
}
impl Sub<f64> for Dual {
    type Output = Dual;
    fn sub(self, o: f64) -> Dual {
        Dual {
            v: self.v - o,
            d: self.d,
        }
    }
}
impl Mul<f64> for Dual {
    type Output = Dual;
    fn mul(self, o: f64) -> Dual {
        Dual {
            v: self.v * o,
            d: self.d * o,
        }
    }
}
impl Div<f64> for Dual {
    type Output = Dual;
    fn div(self, o: f64) -> Dual {
        Dual {
            v: self.v / o,
            d: self.d / o,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f<T: Real>(x: T, y: T) -> T {
        x * y / (x + 2.0) - y * 3.0
    }

    #[test]
    fn derivative_of_a_rational_function() {
        // ∂f/∂x at (1, 2) = y·2/(x+2)² = 4/9; ∂f/∂y = x/(x+2) − 3 = 1/3 − 3.
        let dx = f(Dual { v: 1.0, d: 1.0 }, Dual::cst(2.0));
        let dy = f(Dual::cst(1.0), Dual { v: 2.0, d: 1.0 });
        assert!((dx.d - 4.0 / 9.0).abs() < 1e-15);
        assert!((dy.d - (1.0 / 3.0 - 3.0)).abs() < 1e-15);
        assert_eq!(dx.v, f(1.0, 2.0));
    }
}
