//! Static obstacle shapes and the three queries the game needs of them: does a
//! point lie inside, where is the nearest surface point, and where does a moving
//! point first touch the surface.
//!
//! Own code rather than parry2d: parry's convex polygon keeps its vertices in a
//! `Vec` (an allocator the firmware does not have) and is f32-only, while these
//! queries are a few lines of arithmetic that the fixed-point game shares.
//! Shapes are built and checked in f32, then converted for another [`Real`].

use crate::num::real::{Real, Vec2, Vector, unit};
use core::fmt;

/// Most vertices a convex polygon obstacle may have.
pub const MAX_POLYGON_VERTICES: usize = 8;

/// Why a shape could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum GeometryError {
    /// A coordinate or radius is NaN or infinite.
    NotFinite,
    /// A circle's radius is zero or negative.
    NonPositiveRadius,
    /// A polygon has fewer than 3 or more than [`MAX_POLYGON_VERTICES`] vertices.
    VertexCount,
    /// A polygon's vertices do not go round a convex shape of positive area.
    NotConvex,
}

impl fmt::Display for GeometryError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::NotFinite => "a coordinate or radius is not a finite number",
            Self::NonPositiveRadius => "the radius must be positive",
            Self::VertexCount => "a polygon needs between 3 and 8 vertices",
            Self::NotConvex => {
                "the vertices must go round a convex polygon of positive area, without repeats"
            }
        })
    }
}

impl core::error::Error for GeometryError {}

/// A disc obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle<S: Real = f32> {
    /// Centre, in arena units.
    pub center: S::Vec,
    /// Radius, in arena units.
    pub radius: S,
}

/// A convex polygon obstacle, stored counter-clockwise with its outward edge
/// normals precomputed so queries need no square roots.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConvexPolygon<S: Real = f32> {
    vertices: [S::Vec; MAX_POLYGON_VERTICES],
    normals: [S::Vec; MAX_POLYGON_VERTICES],
    len: u8,
}

impl ConvexPolygon<f32> {
    /// A polygon from its vertices in either winding order.
    pub fn new(points: &[Vec2]) -> Result<Self, GeometryError> {
        if !(3..=MAX_POLYGON_VERTICES).contains(&points.len()) {
            return Err(GeometryError::VertexCount);
        }
        if points.iter().any(|p| !p.is_finite()) {
            return Err(GeometryError::NotFinite);
        }
        let n = points.len();
        let mut vertices = [Vec2::ZERO; MAX_POLYGON_VERTICES];
        vertices[..n].copy_from_slice(points);
        // Shoelace area: positive for counter-clockwise.
        let area: f32 = (0..n)
            .map(|i| points[i].perp_dot(points[(i + 1) % n]))
            .sum();
        if area < 0.0 {
            vertices[..n].reverse();
        }
        let mut normals = [Vec2::ZERO; MAX_POLYGON_VERTICES];
        for i in 0..n {
            let (a, b) = (vertices[i], vertices[(i + 1) % n]);
            // Every other vertex strictly left of every edge: convex, simple
            // (a star turns left everywhere but fails this) and not degenerate.
            // Written as `!(x > 0)` so a NaN from huge coordinates is rejected.
            let left = |v: Vec2| (b - a).perp_dot(v - a) > 0.0;
            let mut others = (0..n).filter(|k| *k != i && *k != (i + 1) % n);
            if !others.all(|k| left(vertices[k])) {
                return Err(GeometryError::NotConvex);
            }
            let edge = unit(b - a).ok_or(GeometryError::NotConvex)?;
            normals[i] = Vec2::new(edge.y, -edge.x);
        }
        Ok(Self {
            vertices,
            normals,
            len: n as u8,
        })
    }
}

impl<S: Real> ConvexPolygon<S> {
    /// The vertices, counter-clockwise.
    #[must_use]
    pub fn vertices(&self) -> &[S::Vec] {
        self.vertices.get(..usize::from(self.len)).unwrap_or(&[])
    }

    fn edges(&self) -> impl Iterator<Item = (S::Vec, S::Vec, S::Vec)> + '_ {
        let n = usize::from(self.len);
        (0..n).map(move |i| {
            (
                self.vertices[i],
                self.vertices[(i + 1) % n],
                self.normals[i],
            )
        })
    }
}

/// A static obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Obstacle<S: Real = f32> {
    /// A disc.
    Circle(Circle<S>),
    /// A convex polygon.
    Polygon(ConvexPolygon<S>),
}

/// Where a moving point first touches an obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Hit<S: Real> {
    /// Fraction of the motion travelled before contact, in `[0, 1]`.
    pub(crate) fraction: S,
    /// Outward unit normal of the surface at the contact.
    pub(crate) normal: S::Vec,
}

impl Obstacle<f32> {
    /// A disc obstacle.
    pub fn circle(center: Vec2, radius: f32) -> Result<Self, GeometryError> {
        if !center.is_finite() || !radius.is_finite() {
            return Err(GeometryError::NotFinite);
        }
        if radius <= 0.0 {
            return Err(GeometryError::NonPositiveRadius);
        }
        Ok(Self::Circle(Circle { center, radius }))
    }

    /// A convex polygon obstacle from its vertices.
    pub fn polygon(points: &[Vec2]) -> Result<Self, GeometryError> {
        ConvexPolygon::new(points).map(Self::Polygon)
    }

    /// The same shape in another number type (its normals converted, not
    /// recomputed, so both games see the same edges).
    #[must_use]
    pub fn convert<T: Real>(&self) -> Obstacle<T> {
        let v = <T::Vec as Vector>::from_vec2;
        match self {
            Self::Circle(c) => Obstacle::Circle(Circle {
                center: v(c.center),
                radius: T::from_f32(c.radius),
            }),
            Self::Polygon(p) => Obstacle::Polygon(ConvexPolygon {
                vertices: p.vertices.map(v),
                normals: p.normals.map(v),
                len: p.len,
            }),
        }
    }
}

impl<S: Real> Obstacle<S> {
    /// Whether `p` lies strictly inside.
    #[must_use]
    #[inline]
    pub fn contains(&self, p: S::Vec) -> bool {
        match self {
            Self::Circle(c) => (p - c.center).length_squared() < c.radius * c.radius,
            Self::Polygon(poly) => poly.edges().all(|(a, _, n)| n.dot(p - a) < S::ZERO),
        }
    }

    /// The nearest point of the obstacle's surface to `p` (`p` itself for a
    /// point on the surface).
    #[must_use]
    #[inline]
    pub fn closest_surface_point(&self, p: S::Vec) -> S::Vec {
        match self {
            Self::Circle(c) => match unit(p - c.center) {
                Some(dir) => c.center + dir * c.radius,
                None => c.center + S::Vec::new(c.radius, S::ZERO),
            },
            Self::Polygon(poly) => {
                let mut best = poly.vertices[0];
                let mut best_d = S::INFINITY;
                for (a, b, _) in poly.edges() {
                    let ab = b - a;
                    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(S::ZERO, S::ONE);
                    let q = a + ab * t;
                    let d = (p - q).length_squared();
                    if d < best_d {
                        best_d = d;
                        best = q;
                    }
                }
                best
            }
        }
    }

    /// Distance from `p` to the obstacle: zero inside.
    #[must_use]
    pub fn distance(&self, p: S::Vec) -> S {
        if self.contains(p) {
            S::ZERO
        } else {
            (self.closest_surface_point(p) - p).length()
        }
    }

    /// The first contact of the point moving from `p` by `motion`, if it enters
    /// the obstacle during that motion. `p` itself must be outside.
    #[must_use]
    #[inline]
    pub(crate) fn cast(&self, p: S::Vec, motion: S::Vec) -> Option<Hit<S>> {
        let zero = S::ZERO;
        match self {
            Self::Circle(c) => {
                let a = motion.length_squared();
                let rel = p - c.center;
                let half_b = rel.dot(motion);
                if a == zero || half_b >= zero {
                    return None; // not moving, or moving away from the centre
                }
                let k = rel.length_squared() - c.radius * c.radius;
                if k < zero {
                    // Already inside (never after a valid step): push out radially.
                    return unit(rel).map(|normal| Hit {
                        fraction: zero,
                        normal,
                    });
                }
                let disc = half_b * half_b - a * k;
                if disc < zero {
                    return None;
                }
                let t = ((-half_b - disc.sqrt()) / a).max(zero);
                (t <= S::ONE).then(|| Hit {
                    fraction: t,
                    normal: (rel + motion * t) / c.radius,
                })
            }
            Self::Polygon(poly) => {
                // Cyrus-Beck clipping of the segment against the edge half-planes;
                // the entry is the latest crossing into an edge's half-plane.
                let (mut t_in, mut t_out) = (-S::INFINITY, S::INFINITY);
                let mut normal = S::Vec::ZERO;
                for (a, _, n) in poly.edges() {
                    let dist = n.dot(p - a); // > 0 outside this edge
                    let rate = n.dot(motion);
                    if rate == zero {
                        if dist >= zero {
                            return None;
                        }
                    } else {
                        let t = -dist / rate;
                        if rate < zero {
                            if t > t_in {
                                t_in = t;
                                normal = n;
                            }
                        } else {
                            t_out = t_out.min(t);
                        }
                    }
                }
                (normal != S::Vec::ZERO && t_in <= t_out && t_in <= S::ONE && t_out >= zero)
                    .then_some(Hit {
                        fraction: t_in.max(zero),
                        normal,
                    })
            }
        }
    }

    /// Smallest and largest corner of the obstacle's bounding box.
    #[must_use]
    pub fn bounds(&self) -> (S::Vec, S::Vec) {
        match self {
            Self::Circle(c) => {
                let r = S::Vec::splat(c.radius);
                (c.center - r, c.center + r)
            }
            Self::Polygon(poly) => poly.vertices().iter().fold(
                (S::Vec::splat(S::INFINITY), S::Vec::splat(-S::INFINITY)),
                |(lo, hi), v| (lo.min(*v), hi.max(*v)),
            ),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Obstacle {
        Obstacle::polygon(&[
            Vec2::new(-0.5, -0.5),
            Vec2::new(-0.5, 0.5),
            Vec2::new(0.5, 0.5),
            Vec2::new(0.5, -0.5),
        ])
        .unwrap()
    }

    #[test]
    fn polygon_accepts_either_winding_and_rejects_bad_shapes() {
        assert!(matches!(square(), Obstacle::Polygon(_)));
        let collinear = [Vec2::ZERO, Vec2::X, Vec2::X * 2.0];
        assert_eq!(Obstacle::polygon(&collinear), Err(GeometryError::NotConvex));
        let bowtie = [
            Vec2::ZERO,
            Vec2::new(1.0, 1.0),
            Vec2::new(1.0, 0.0),
            Vec2::new(0.0, 1.0),
        ];
        assert_eq!(Obstacle::polygon(&bowtie), Err(GeometryError::NotConvex));
        // A pentagram turns left at every vertex and has positive area.
        let star: Vec<Vec2> = [0, 2, 4, 1, 3]
            .iter()
            .map(|k| {
                let a = core::f32::consts::TAU * *k as f32 / 5.0;
                Vec2::new(a.cos(), a.sin())
            })
            .collect();
        assert_eq!(Obstacle::polygon(&star), Err(GeometryError::NotConvex));
        let huge = [Vec2::ZERO, Vec2::new(3e38, 0.0), Vec2::new(-3e38, 3e38)];
        assert_eq!(Obstacle::polygon(&huge), Err(GeometryError::NotConvex));
        assert_eq!(
            Obstacle::polygon(&[Vec2::ZERO, Vec2::X]),
            Err(GeometryError::VertexCount)
        );
        let nan = [Vec2::ZERO, Vec2::X, Vec2::new(f32::NAN, 1.0)];
        assert_eq!(Obstacle::polygon(&nan), Err(GeometryError::NotFinite));
        assert_eq!(
            Obstacle::circle(Vec2::ZERO, 0.0),
            Err(GeometryError::NonPositiveRadius)
        );
    }

    #[test]
    fn contains_and_distance() {
        let sq = square();
        assert!(sq.contains(Vec2::ZERO));
        assert!(!sq.contains(Vec2::new(0.6, 0.0)));
        assert!((sq.distance(Vec2::new(1.0, 0.0)) - 0.5).abs() < 1e-6);
        assert!((sq.distance(Vec2::new(1.5, 1.5)) - 2f32.sqrt()).abs() < 1e-6);
        let c = Obstacle::circle(Vec2::new(1.0, 1.0), 0.5).unwrap();
        assert!((c.distance(Vec2::new(1.0, 2.0)) - 0.5).abs() < 1e-6);
        assert_eq!(c.distance(Vec2::new(1.1, 1.0)), 0.0);
    }

    #[test]
    fn casts_find_the_first_contact_and_its_normal() {
        let sq = square();
        let hit = sq.cast(Vec2::new(-1.0, 0.0), Vec2::new(1.0, 0.0)).unwrap();
        assert!((hit.fraction - 0.5).abs() < 1e-6);
        assert_eq!(hit.normal, Vec2::new(-1.0, 0.0));
        assert!(sq.cast(Vec2::new(-1.0, 0.0), Vec2::new(0.4, 0.0)).is_none());
        assert!(sq.cast(Vec2::new(-1.0, 1.0), Vec2::new(2.0, 0.0)).is_none());
        let c = Obstacle::circle(Vec2::ZERO, 0.5).unwrap();
        let hit = c.cast(Vec2::new(0.0, 1.0), Vec2::new(0.0, -1.0)).unwrap();
        assert!((hit.fraction - 0.5).abs() < 1e-6);
        assert!((hit.normal - Vec2::Y).length() < 1e-6);
        assert!(c.cast(Vec2::new(0.0, 1.0), Vec2::new(0.0, 1.0)).is_none());
    }
}
