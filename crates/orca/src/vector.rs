//! `Vector2`: RVO2's 2-D f32 vector, with RVO2's rounding points.
//!
//! Vector ÷ scalar is `inv = 1/s` then a multiply by `inv` on each component, as RVO2 does;
//! a true division would round differently and break bit-exactness. No operation here may be
//! contracted into a fused multiply-add (Rust never does so unless `mul_add` is called).

use std::ops::{Add, Div, Mul, Neg, Sub};

/// A 2-D vector in f32 (metres, or metres per second).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vector2 {
    pub x: f32,
    pub y: f32,
}

impl Vector2 {
    /// The zero vector.
    pub const ZERO: Vector2 = Vector2 { x: 0.0, y: 0.0 };

    /// A vector from its components.
    #[inline]
    pub const fn new(x: f32, y: f32) -> Self {
        Vector2 { x, y }
    }

    /// Dot product `x·x' + y·y'`.
    #[inline]
    pub fn dot(self, o: Vector2) -> f32 {
        self.x * o.x + self.y * o.y
    }

    /// `absSq(a) = a·a`.
    #[inline]
    pub fn abs_sq(self) -> f32 {
        self.dot(self)
    }

    /// Euclidean length, `sqrt(absSq)`.
    #[inline]
    pub fn abs(self) -> f32 {
        self.abs_sq().sqrt()
    }

    /// `a / abs(a)`, by reciprocal multiplication. NaN for the zero vector, as in RVO2:
    /// callers guard the cases where that can happen.
    #[inline]
    pub fn normalize(self) -> Vector2 {
        self / self.abs()
    }

    /// True when both components are finite.
    #[inline]
    pub fn is_finite(self) -> bool {
        self.x.is_finite() && self.y.is_finite()
    }
}

/// `det(a, b) = a.x·b.y − a.y·b.x`, the 2-D cross product.
#[inline]
pub fn det(a: Vector2, b: Vector2) -> f32 {
    a.x * b.y - a.y * b.x
}

/// `leftOf(a, b, c) = det(a − c, b − a)`: positive when c is left of the line a→b.
#[inline]
pub fn left_of(a: Vector2, b: Vector2, c: Vector2) -> f32 {
    det(a - c, b - a)
}

impl Add for Vector2 {
    type Output = Vector2;
    #[inline]
    fn add(self, o: Vector2) -> Vector2 {
        Vector2::new(self.x + o.x, self.y + o.y)
    }
}

impl Sub for Vector2 {
    type Output = Vector2;
    #[inline]
    fn sub(self, o: Vector2) -> Vector2 {
        Vector2::new(self.x - o.x, self.y - o.y)
    }
}

impl Neg for Vector2 {
    type Output = Vector2;
    #[inline]
    fn neg(self) -> Vector2 {
        Vector2::new(-self.x, -self.y)
    }
}

impl Mul<f32> for Vector2 {
    type Output = Vector2;
    #[inline]
    fn mul(self, s: f32) -> Vector2 {
        Vector2::new(self.x * s, self.y * s)
    }
}

impl Mul<Vector2> for f32 {
    type Output = Vector2;
    #[inline]
    fn mul(self, v: Vector2) -> Vector2 {
        Vector2::new(self * v.x, self * v.y)
    }
}

impl Div<f32> for Vector2 {
    type Output = Vector2;
    /// RVO2's `operator/`: multiply by the reciprocal.
    #[inline]
    fn div(self, s: f32) -> Vector2 {
        let inv = 1.0 / s;
        Vector2::new(self.x * inv, self.y * inv)
    }
}
