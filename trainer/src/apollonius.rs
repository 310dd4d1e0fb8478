//! The area of an evader's Apollonius dominance region: the points it can
//! reach before every pursuer. Against pursuer `i` (speed ratio
//! `k = v_e / v_p < 1`) that is the Apollonius disk `|X - E| < k |X - P_i|`,
//! centre `(E - k^2 P_i) / (1 - k^2)`, radius `k |E - P_i| / (1 - k^2)`; the
//! region is the intersection of those disks, and its area is computed
//! exactly from the boundary arcs with Green's theorem (not clipped to the
//! arena).

use std::f64::consts::TAU;

/// A disk.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disk {
    /// Centre.
    pub center: [f64; 2],
    /// Radius.
    pub radius: f64,
}

/// The Apollonius disk of an evader at `e` against a pursuer at `p`, or `None`
/// when the evader is not slower (`ratio >= 1`: the region is unbounded).
pub fn apollonius_disk(e: [f64; 2], p: [f64; 2], ratio: f64) -> Option<Disk> {
    if !(0.0..1.0).contains(&ratio) {
        return None;
    }
    let k2 = ratio * ratio;
    let s = 1.0 - k2;
    let center = [(e[0] - k2 * p[0]) / s, (e[1] - k2 * p[1]) / s];
    let radius = ratio * ((e[0] - p[0]).powi(2) + (e[1] - p[1]).powi(2)).sqrt() / s;
    Some(Disk { center, radius })
}

fn inside(d: &Disk, x: f64, y: f64) -> bool {
    (x - d.center[0]).powi(2) + (y - d.center[1]).powi(2) <= d.radius * d.radius * (1.0 + 1e-12)
}

/// Exact area of the intersection of `disks` (0 for none).
pub fn intersection_area(disks: &[Disk]) -> f64 {
    if disks.is_empty() {
        return 0.0;
    }
    let mut twice_area = 0.0;
    for (i, di) in disks.iter().enumerate() {
        if di.radius <= 0.0 {
            return 0.0;
        }
        // Identical disks share one boundary: count it once.
        if disks[..i].contains(di) {
            continue;
        }
        // Angles on circle i where it crosses another circle.
        let mut cuts = vec![0.0, TAU];
        for (j, dj) in disks.iter().enumerate() {
            let (dx, dy) = (dj.center[0] - di.center[0], dj.center[1] - di.center[1]);
            let d = (dx * dx + dy * dy).sqrt();
            if j == i || d == 0.0 {
                continue;
            }
            let c = (di.radius * di.radius + d * d - dj.radius * dj.radius) / (2.0 * di.radius * d);
            if c.abs() < 1.0 {
                let phi = dy.atan2(dx);
                let half = c.acos();
                cuts.push((phi - half).rem_euclid(TAU));
                cuts.push((phi + half).rem_euclid(TAU));
            }
        }
        cuts.sort_by(f64::total_cmp);
        // Each piece between cuts is either inside every other disk or not.
        for w in cuts.windows(2) {
            let (a, b) = (w[0], w[1]);
            if b - a <= 0.0 {
                continue;
            }
            let mid = 0.5 * (a + b);
            let (mx, my) = (
                di.center[0] + di.radius * mid.cos(),
                di.center[1] + di.radius * mid.sin(),
            );
            if disks
                .iter()
                .enumerate()
                .all(|(j, dj)| j == i || inside(dj, mx, my))
            {
                let (r, cx, cy) = (di.radius, di.center[0], di.center[1]);
                twice_area +=
                    r * cx * (b.sin() - a.sin()) - r * cy * (b.cos() - a.cos()) + r * r * (b - a);
            }
        }
    }
    0.5 * twice_area
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn disk(x: f64, y: f64, r: f64) -> Disk {
        Disk {
            center: [x, y],
            radius: r,
        }
    }

    #[test]
    fn cases_by_hand() {
        assert!((intersection_area(&[disk(0.0, 0.0, 1.0)]) - PI).abs() < 1e-12);
        // A disk inside another: the smaller one.
        assert!(
            (intersection_area(&[disk(0.0, 0.0, 2.0), disk(0.5, 0.0, 1.0)]) - PI).abs() < 1e-12
        );
        // The same disk twice (two pursuers in one place): counted once.
        assert!(
            (intersection_area(&[disk(0.2, 0.1, 1.0), disk(0.2, 0.1, 1.0)]) - PI).abs() < 1e-12
        );
        // Disjoint disks: nothing.
        assert_eq!(
            intersection_area(&[disk(0.0, 0.0, 1.0), disk(3.0, 0.0, 1.0)]),
            0.0
        );
        // Two unit disks with centres 1 apart: the lens 2*pi/3 - sqrt(3)/2.
        let lens = 2.0 * PI / 3.0 - 3f64.sqrt() / 2.0;
        assert!(
            (intersection_area(&[disk(0.0, 0.0, 1.0), disk(1.0, 0.0, 1.0)]) - lens).abs() < 1e-12
        );
    }

    #[test]
    fn agrees_with_dense_sampling() {
        let disks = [
            disk(0.0, 0.0, 1.0),
            disk(0.8, 0.3, 0.9),
            disk(0.2, 0.7, 0.8),
        ];
        let n = 1500;
        let mut hits = 0usize;
        for a in 0..n {
            for b in 0..n {
                let (x, y) = (
                    -1.0 + 2.0 * (a as f64 + 0.5) / n as f64,
                    -1.0 + 2.0 * (b as f64 + 0.5) / n as f64,
                );
                hits += usize::from(disks.iter().all(|d| inside(d, x, y)));
            }
        }
        let sampled = 4.0 * hits as f64 / (n * n) as f64;
        let exact = intersection_area(&disks);
        assert!((sampled - exact).abs() < 2e-3, "{sampled} vs {exact}");
    }

    #[test]
    fn apollonius_disk_is_the_equal_time_circle() {
        let (e, p, k) = ([0.2, 0.1], [-0.5, 0.4], 0.7);
        let d = apollonius_disk(e, p, k).unwrap();
        for t in 0..16 {
            let a = t as f64 * TAU / 16.0;
            let x = [
                d.center[0] + d.radius * a.cos(),
                d.center[1] + d.radius * a.sin(),
            ];
            let de = ((x[0] - e[0]).powi(2) + (x[1] - e[1]).powi(2)).sqrt();
            let dp = ((x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2)).sqrt();
            assert!((de - k * dp).abs() < 1e-12);
        }
        assert!(apollonius_disk(e, p, 1.0).is_none());
    }
}
