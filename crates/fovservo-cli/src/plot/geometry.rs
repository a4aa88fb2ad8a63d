//! What the plots draw, computed from a scenario's model: the image domain,
//! the safe set in task space, the FOV wedges, level sets.

use fovservo::{Rig, Vec2};
use fovservo_sim::Model;

/// The image-space domain polygon (J with the collar for Case 1, the box
/// otherwise) and, for Case 1, the triangle J without the collar.
pub fn image_domain(model: &Model) -> (Vec<Vec2>, Option<Vec<Vec2>>) {
    let outer = match model {
        Model::ParallelChain(p) => {
            let (lo, hi) = p.image_nf().ends();
            Some(vec![Vec2::new(lo, lo), Vec2::new(lo, hi), Vec2::new(hi, hi)])
        }
        _ => None,
    };
    (model.safe_image_polygon(), outer)
}

/// The safe set in task space: the image domain's boundary, sampled densely
/// and triangulated.
pub fn safe_set(model: &Model) -> Vec<Vec2> {
    let Some(rig) = model.rig() else { return Vec::new() };
    let (poly, _) = image_domain(model);
    let mut out = Vec::new();
    const PER_EDGE: usize = 200;
    for i in 0..poly.len() {
        let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
        for k in 0..PER_EDGE {
            let y = a + (b - a) * (k as f64 / PER_EDGE as f64);
            if let Ok(x) = rig.triangulate(y) {
                out.push(x);
            }
        }
    }
    out
}

/// The visible set polygon, clipped to the box `[lo, hi]`.
pub fn visible_polygon(rig: &Rig, lo: Vec2, hi: Vec2) -> Vec<Vec2> {
    let mut poly: Vec<Vec2> = rig.visible_set().vertices().to_vec();
    // Sutherland–Hodgman against the four sides of the box.
    let sides: [(Vec2, f64); 4] = [
        (Vec2::new(1.0, 0.0), -lo[0]),
        (Vec2::new(-1.0, 0.0), hi[0]),
        (Vec2::new(0.0, 1.0), -lo[1]),
        (Vec2::new(0.0, -1.0), hi[1]),
    ];
    for (n, c) in sides {
        let inside = |p: &Vec2| n.dot(p) + c >= 0.0;
        let mut out = Vec::new();
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let ta = n.dot(&a) + c;
                let tb = n.dot(&b) + c;
                out.push(a + (b - a) * (ta / (ta - tb)));
            }
        }
        poly = out;
        if poly.is_empty() {
            break;
        }
    }
    poly
}

/// The part of segment `a→b` inside the box `[lo, hi]` (Liang–Barsky).
/// Plot backends clamp coordinates outside the view one axis at a time,
/// which bends lines; everything drawn is clipped here first.
pub fn clip_segment(a: Vec2, b: Vec2, lo: Vec2, hi: Vec2) -> Option<(Vec2, Vec2)> {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for i in 0..2 {
        for (p, q) in [(-d[i], a[i] - lo[i]), (d[i], hi[i] - a[i])] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
            }
        }
    }
    (t0 <= t1).then(|| (a + d * t0, a + d * t1))
}

/// Line segments of the level set `f = level` on a grid over `[lo, hi]`
/// (marching squares; cells with an undefined corner are skipped).
pub fn contour(
    f: &dyn Fn(Vec2) -> Option<f64>,
    lo: Vec2,
    hi: Vec2,
    n: usize,
    level: f64,
) -> Vec<(Vec2, Vec2)> {
    let at = |i: usize, j: usize| {
        Vec2::new(
            lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64,
            lo[1] + (hi[1] - lo[1]) * j as f64 / n as f64,
        )
    };
    let values: Vec<Option<f64>> = (0..=n)
        .flat_map(|j| (0..=n).map(move |i| (i, j)))
        .map(|(i, j)| f(at(i, j)))
        .collect();
    let v = |i: usize, j: usize| values[j * (n + 1) + i];
    let mut segs = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let corners = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
            let vals: Vec<f64> = corners.iter().filter_map(|&(a, b)| v(a, b)).collect();
            if vals.len() < 4 {
                continue;
            }
            let mut pts = Vec::new();
            for e in 0..4 {
                let (a, b) = (corners[e], corners[(e + 1) % 4]);
                let (va, vb) = (vals[e], vals[(e + 1) % 4]);
                if (va - level) * (vb - level) < 0.0 {
                    let t = (level - va) / (vb - va);
                    pts.push(at(a.0, a.1) + (at(b.0, b.1) - at(a.0, a.1)) * t);
                }
            }
            if pts.len() >= 2 {
                segs.push((pts[0], pts[1]));
            }
            if pts.len() == 4 {
                segs.push((pts[2], pts[3]));
            }
        }
    }
    segs
}

#[cfg(test)]
mod tests {
    use super::*;
    use fovservo::Fov;

    #[test]
    fn visible_polygon_is_clipped_not_distorted() {
        let rig = Rig::parallel(1.0, Fov::new(-0.5, 0.5).unwrap()).unwrap();
        let poly = visible_polygon(&rig, Vec2::new(-20.0, -11.0), Vec2::new(20.0, 21.0));
        eprintln!("{poly:?}");
        for p in &poly {
            // Every vertex lies in V (up to rounding).
            let y = rig.image(*p).unwrap();
            assert!(y[0] >= -0.5 - 1e-9 && y[1] <= 0.5 + 1e-9, "{p} {y}");
        }
    }
}
