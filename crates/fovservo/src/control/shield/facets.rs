//! The shrunk safe set as half-spaces of task space, and bounds of φ̃ over
//! image boxes: what the shield's exact checks are built from.
//!
//! ```text
//! image facet      w_jᵀ y + c_j ≥ need · |w_j|          (distance to facet j ≥ need)
//! camera map       y_i = ℓ_i(x) / d_i(x),   ℓ_i, d_i affine,  d_i > 0 in front
//! task half-space  Σ_i w_ji ℓ_i(x) + (c_j − need |w_j|) d(x) ≥ 0     when every y_i in
//!                  facet j shares one denominator d (multiply through by d > 0)
//! ```
//!
//! Every rig the library builds has this form, and for every NF it pairs
//! them with each facet involves either one image coordinate or coordinates
//! with one common denominator:
//!
//! | rig, NF | facets (shrunk by `need`) | in task space |
//! |---|---|---|
//! | Case 1, chain (eq. 2.15) | `y1 ≥ y_min + n`, `y2 − y1 ≥ ρ + √2 n`, `y2 ≤ y_max − n` | `x1 − δ/2 − (y_min + n) x2 ≥ 0`, `δ − (ρ + √2 n) x2 ≥ 0`, `(y_max − n) x2 − x1 − δ/2 ≥ 0` |
//! | any planar rig, box (eq. 2.21) | `lo_i + n ≤ y_i ≤ hi_i − n` | `(r₀ − (lo_i + n) r₁)·x + t₀ − (lo_i + n) t₁ ≥ 0` and likewise for `hi_i` (camera i's pose `(R, t)`, rows r₀, r₁) |
//! | rectified stereo, prism | `y1 ≥ u_min + n`, `y2 − y1 ≥ ρ + √2 n`, `y2 ≤ u_max − n`, `v_min + n ≤ y3 ≤ v_max − n` | the same with `X_rig = Rᵀ (x − p)` (rig pose R, p): planes of the world |
//!
//! | general rig (cameras of different depths), chain | `y1 ≥ y_min + n`, `y2 ≤ y_max − n` as for a box rig; the collar `y2 − y1 ≥ ρ + √2 n` | two half-planes, and the collar `n₁ d₂ + n₂ d₁ ≥ 0` ([`MixedFacet`]: quadratic in x, not a half-plane) |
//!
//! On the set where every depth `d_i > 0`, each task half-space holds
//! exactly when its image facet does, so the shrunk safe set
//! `{x : dist(c(x), ∂I) ≥ need}` is `{d_i > 0 ∀i} ∩ ⋂_j {h_j ≥ 0}`: an
//! intersection of half-spaces (and open half-spaces for the depths), with,
//! on a general rig, the collar of two depths besides. The shield checks
//! every kind along a hold.

use crate::camera::PlanarCamera;
use crate::camera_map::CameraMap;
use crate::error::Error;
use crate::math::{Real, Vec2, VecN};
use crate::nav::{BoxNf, ChainNf, Form, NavigationFunction, Pullback, CHAIN_MAX};
use crate::rig::Rig;
use crate::stereo::{PrismNf, StereoRig, Vec3};
#[cfg(not(feature = "std"))]
#[allow(unused_imports)]
use nalgebra::{ComplexField as _, RealField as _};

/// The most facets an image domain may have (the longest chain).
pub const MAX_FACETS: usize = CHAIN_MAX + 1;

/// Two denominators are one when their coefficients agree to this relative
/// precision (they are built by the same arithmetic, so they agree exactly
/// for Case 1 and stereo; a general rig's cameras never come this close).
const SAME_DENOMINATOR: Real = 1e-12;

/// An affine function `ℓ(x) = linear · x + offset` on task space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine<const N: usize> {
    /// The gradient.
    pub linear: VecN<N>,
    /// The value at the origin.
    pub offset: Real,
}

impl<const N: usize> Affine<N> {
    /// `ℓ(x)`.
    pub fn at(&self, x: VecN<N>) -> Real {
        self.linear.dot(&x) + self.offset
    }

    /// The coefficients `(q₀, q₁, q₂)` of `ℓ(x(s)) = q₀ + q₁ s + q₂ s²` along
    /// the parabola `x(s) = x₀ + v s + ½ a s²`.
    pub fn along(&self, x0: VecN<N>, v: VecN<N>, a: VecN<N>) -> [Real; 3] {
        [self.at(x0), self.linear.dot(&v), 0.5 * self.linear.dot(&a)]
    }

    fn scaled_sum(&self, w: Real, other: &Self) -> Self {
        Self {
            linear: self.linear + other.linear * w,
            offset: self.offset + other.offset * w,
        }
    }

    fn same_as(&self, other: &Self) -> bool {
        let scale = self.linear.norm() + self.offset.abs() + other.linear.norm() + other.offset.abs();
        (self.linear - other.linear).norm() + (self.offset - other.offset).abs() <= SAME_DENOMINATOR * scale
    }
}

/// One image coordinate as a ratio of affine functions of the task-space
/// point, `y_i = numerator(x) / denominator(x)`, the denominator being the
/// depth (> 0 in front of the camera).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ratio<const N: usize> {
    /// `ℓ_i`.
    pub numerator: Affine<N>,
    /// `d_i`.
    pub denominator: Affine<N>,
}

/// A facet of an image domain: slack `weights · y + offset ≥ 0` inside, and
/// the distance to it `slack / |weights|`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageFacet<const N: usize> {
    /// `w`.
    pub weights: VecN<N>,
    /// `c`.
    pub offset: Real,
}

/// The facets of a polytope image domain (at most [`MAX_FACETS`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageFacets<const N: usize> {
    facets: [ImageFacet<N>; MAX_FACETS],
    count: usize,
}

impl<const N: usize> ImageFacets<N> {
    /// The facets from a list.
    ///
    /// # Panics
    /// With more than [`MAX_FACETS`] facets.
    pub fn from_slice(list: &[ImageFacet<N>]) -> Self {
        let mut facets = [ImageFacet {
            weights: VecN::<N>::zeros(),
            offset: 0.0,
        }; MAX_FACETS];
        facets[..list.len()].copy_from_slice(list);
        Self {
            facets,
            count: list.len(),
        }
    }

    /// The facets.
    pub fn as_slice(&self) -> &[ImageFacet<N>] {
        &self.facets[..self.count]
    }
}

/// A shrunk facet whose image coordinates are seen with two different
/// depths (a chain NF's collar `y2 − y1 ≥ ρ + √2 n` on a rig whose cameras
/// do not share their depth, e.g. a rotated camera 2): the slack is
/// `first(x) + second(x) ≥ 0`, a sum of two ratios of affine functions, one
/// per depth (the facet's offset folded into `first`). It is not a
/// half-space; cleared of its positive denominators it is the quadratic
/// `n₁ d₂ + n₂ d₁ ≥ 0` of task space.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MixedFacet<const N: usize> {
    /// The coordinates seen with the first depth, with the facet's offset.
    pub first: Ratio<N>,
    /// The coordinates seen with the second depth.
    pub second: Ratio<N>,
    /// `|w|`, the norm of the facet's image weights (slack / `|w|` is the
    /// distance to it).
    pub norm: Real,
}

impl<const N: usize> MixedFacet<N> {
    /// The slack `first(x) + second(x)` in image units (the depths must be
    /// positive).
    pub fn slack(&self, x: VecN<N>) -> Real {
        let r = |q: &Ratio<N>| q.numerator.at(x) / q.denominator.at(x);
        r(&self.first) + r(&self.second)
    }
}

/// The shrunk safe set in task space: closed half-spaces `h_j(x) ≥ 0` (the
/// facets), open ones `d_i(x) > 0` (the depths) and, on rigs whose cameras do
/// not share their depth, facets of two depths ([`MixedFacet`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSpaces<const N: usize> {
    facets: [Affine<N>; MAX_FACETS],
    count: usize,
    depths: [Affine<N>; 2],
    depth_count: usize,
    mixed: [Option<MixedFacet<N>>; MAX_FACETS],
    mixed_count: usize,
}

impl<const N: usize> HalfSpaces<N> {
    /// The facets `h_j ≥ 0`.
    pub fn facets(&self) -> &[Affine<N>] {
        &self.facets[..self.count]
    }

    /// The depths `d_i > 0` (one per distinct denominator).
    pub fn depths(&self) -> &[Affine<N>] {
        &self.depths[..self.depth_count]
    }

    /// The facets of two depths (none for Case 1, box NFs and the stereo
    /// pair).
    pub fn mixed(&self) -> impl Iterator<Item = &MixedFacet<N>> {
        self.mixed[..self.mixed_count].iter().flatten()
    }

    /// Whether `x` is in the set.
    pub fn contains(&self, x: VecN<N>) -> bool {
        self.depths().iter().all(|d| d.at(x) > 0.0)
            && self.facets().iter().all(|h| h.at(x) >= 0.0)
            && self.mixed().all(|m| m.slack(x) >= 0.0)
    }
}

/// What the shield needs of an image-space NF whose domain is a convex
/// polytope: its facets, and an upper bound of `φ̃` over a box.
pub trait PolytopeNf<const N: usize>: NavigationFunction<N> {
    /// The facets; [`NavigationFunction::boundary_distance`] is the least
    /// `slack / |w|` over them.
    fn facets(&self) -> ImageFacets<N>;

    /// An upper bound of `φ̃` over the box `[lo, hi]` (component-wise)
    /// within the domain; 1 when the box reaches the boundary or beyond.
    fn value_bound(&self, lo: VecN<N>, hi: VecN<N>) -> Real;
}

/// `max ‖y − y*‖²` over the box `[lo, hi]` (each term at the farther end).
fn farthest_squared<const N: usize>(goal: VecN<N>, lo: VecN<N>, hi: VecN<N>) -> Real {
    (0..N)
        .map(|i| {
            let d = (lo[i] - goal[i]).abs().max((hi[i] - goal[i]).abs());
            d * d
        })
        .sum()
}

/// The least value of `w · y + c` over the box `[lo, hi]` (each term at the
/// end its weight's sign picks).
fn least_slack<const N: usize>(w: VecN<N>, c: Real, lo: VecN<N>, hi: VecN<N>) -> Real {
    c + (0..N).map(|i| (w[i] * lo[i]).min(w[i] * hi[i])).sum::<Real>()
}

/// The bound of the chain and prism NFs over a box:
///
/// ```text
/// φ̃ = γ / (γᵏ + β)^{1/k} = (γᵏ / (γᵏ + β))^{1/k}   increasing in γ, decreasing in β ≥ 0
/// γ ≤ γ̄ = Σ_i max((lo_i − y*_i)², (hi_i − y*_i)²)
/// β = Π g_j,  g_j = s_j (s_j + 2ρ_j) (paper) or s_j (affine form), increasing in the slack s_j ≥ 0,
///             s_j ≥ s̲_j (least over the box)
/// φ̃ ≤ γ̄ / (γ̄ᵏ + Π g_j(s̲_j))^{1/k}
/// ```
fn product_bound(gamma: Real, k: Real, form: Form, slacks: impl Iterator<Item = (Real, Real)>) -> Real {
    let mut beta = 1.0;
    for (s, rho) in slacks {
        if s.is_nan() || s <= 0.0 {
            return 1.0;
        }
        beta *= form.factor(s, rho).0;
    }
    if gamma <= 0.0 {
        return 0.0;
    }
    let v = gamma / (gamma.powf(k) + beta).powf(1.0 / k);
    if v.is_finite() {
        v.min(1.0)
    } else {
        1.0
    }
}

impl<const N: usize> PolytopeNf<N> for ChainNf<N> {
    fn facets(&self) -> ImageFacets<N> {
        let (lower, upper) = self.ends();
        let collars = self.collars();
        let mut list = [ImageFacet {
            weights: VecN::<N>::zeros(),
            offset: 0.0,
        }; MAX_FACETS];
        // Facet i: y_{i+1} − y_i − ρ_i ≥ 0 with y_0 = lower, y_{N+1} = upper.
        for (i, facet) in list.iter_mut().enumerate().take(N + 1) {
            if i < N {
                facet.weights[i] = 1.0;
            } else {
                facet.offset += upper;
            }
            if i >= 1 {
                facet.weights[i - 1] = -1.0;
            } else {
                facet.offset -= lower;
            }
            facet.offset -= collars[i];
        }
        ImageFacets::from_slice(&list[..N + 1])
    }

    fn value_bound(&self, lo: VecN<N>, hi: VecN<N>) -> Real {
        let gamma = farthest_squared(self.goal(), lo, hi);
        let facets = self.facets();
        let collars = self.collars();
        product_bound(
            gamma,
            self.k(),
            self.form(),
            facets
                .as_slice()
                .iter()
                .zip(collars)
                .map(|(f, &rho)| (least_slack(f.weights, f.offset, lo, hi), rho)),
        )
    }
}

impl PolytopeNf<3> for PrismNf {
    fn facets(&self) -> ImageFacets<3> {
        let list: [ImageFacet<3>; 5] = core::array::from_fn(|i| {
            let (a, b, rho) = self.facet(i);
            ImageFacet {
                weights: a,
                offset: b - rho,
            }
        });
        ImageFacets::from_slice(&list)
    }

    fn value_bound(&self, lo: Vec3, hi: Vec3) -> Real {
        let gamma = farthest_squared(self.goal(), lo, hi);
        product_bound(
            gamma,
            self.k(),
            self.form(),
            (0..5).map(|i| {
                let (a, b, rho) = self.facet(i);
                (least_slack(a, b - rho, lo, hi), rho)
            }),
        )
    }
}

impl PolytopeNf<2> for BoxNf {
    fn facets(&self) -> ImageFacets<2> {
        let (lo, hi) = (self.lower(), self.upper());
        ImageFacets::from_slice(&[
            ImageFacet {
                weights: Vec2::new(1.0, 0.0),
                offset: -lo[0],
            },
            ImageFacet {
                weights: Vec2::new(-1.0, 0.0),
                offset: hi[0],
            },
            ImageFacet {
                weights: Vec2::new(0.0, 1.0),
                offset: -lo[1],
            },
            ImageFacet {
                weights: Vec2::new(0.0, -1.0),
                offset: hi[1],
            },
        ])
    }

    /// ```text
    /// s = rescale(y) ∈ [s̲, s̄] (affine, increasing);  f_i = (s_i − s*_i)/sqrt(¼ − s_i²) increasing
    /// f ∈ F = Π [f_i(s̲_i), f_i(s̄_i)];  φ̄ = ½ fᵀ K f convex, so max over F at one of its 4 corners
    /// φ̃ = φ̄ / (1 + φ̄) increasing in φ̄
    /// ```
    ///
    /// The affine form: `γ = eᵀKe` is convex, so its maximum over the box
    /// of `s` is at one of the 4 corners; each slack `½ ± s_i` is least at
    /// one end; then the chain and prism bound `γ̄ / (γ̄ᵏ + Π s̲_j)^{1/k}`.
    fn value_bound(&self, lo: Vec2, hi: Vec2) -> Real {
        let (s_lo, s_hi) = (self.rescale(&lo), self.rescale(&hi));
        let goal = self.goal_rescaled();
        if let Some(k) = self.k() {
            let mut gamma: Real = 0.0;
            for s1 in [s_lo[0], s_hi[0]] {
                for s2 in [s_lo[1], s_hi[1]] {
                    let e = Vec2::new(s1, s2) - goal;
                    gamma = gamma.max(e.dot(&(self.gain() * e)));
                }
            }
            let slacks = [0.5 + s_lo[0], 0.5 - s_hi[0], 0.5 + s_lo[1], 0.5 - s_hi[1]];
            return product_bound(gamma, k, Form::Affine, slacks.into_iter().map(|s| (s, 0.0)));
        }
        let mut ends = [[0.0; 2]; 2];
        for i in 0..2 {
            for (j, s) in [s_lo[i], s_hi[i]].into_iter().enumerate() {
                let q2 = (0.5 - s) * (0.5 + s);
                if q2.is_nan() || q2 <= 0.0 {
                    return 1.0;
                }
                ends[i][j] = (s - goal[i]) / q2.sqrt();
            }
        }
        let k = self.gain();
        let mut phibar: Real = 0.0;
        for f1 in ends[0] {
            for f2 in ends[1] {
                let f = Vec2::new(f1, f2);
                phibar = phibar.max(0.5 * f.dot(&(k * f)));
            }
        }
        let v = phibar / (1.0 + phibar);
        if v.is_finite() {
            v.min(1.0)
        } else {
            1.0
        }
    }
}

/// What the shield needs of a camera map and its safe image set: the planar
/// pullback and the stereo one. The required methods describe the image as
/// ratios of affine functions and the domain as a polytope;
/// [`SafeImage::safe_half_spaces`] builds the shrunk safe set in task space
/// from them.
pub trait SafeImage<const N: usize> {
    /// `c⁻¹(y)`, if `y` triangulates.
    fn triangulate(&self, y: VecN<N>) -> Option<VecN<N>>;
    /// The signed distance of the image of `x` to the boundary of the safe
    /// image set (−∞ when the point does not project).
    fn distance(&self, x: VecN<N>) -> Real;
    /// `φ(x)`.
    ///
    /// # Errors
    /// Outside the NF's domain.
    fn value(&self, x: VecN<N>) -> Result<Real, Error>;
    /// Each image coordinate as `y_i = ℓ_i(x) / d_i(x)`.
    fn image_ratios(&self) -> [Ratio<N>; N];
    /// The facets of the safe image set.
    fn image_facets(&self) -> ImageFacets<N>;
    /// An upper bound of `φ̃` over an image box (1 when it reaches the boundary).
    fn value_bound(&self, lo: VecN<N>, hi: VecN<N>) -> Real;

    /// `∇φ(x)`.
    ///
    /// # Errors
    /// Outside the NF's domain.
    fn gradient(&self, x: VecN<N>) -> Result<VecN<N>, Error>;

    /// The shrunk safe set `{x : distance(x) ≥ need}` as half-spaces (module
    /// doc) and, where a facet mixes image coordinates of two different
    /// depths (a chain NF on a rig whose cameras do not share their depth),
    /// [`MixedFacet`]s; `None` when a facet involves more than two depths.
    fn safe_half_spaces(&self, need: Real) -> Option<HalfSpaces<N>> {
        let ratios = self.image_ratios();
        let zero = Affine {
            linear: VecN::<N>::zeros(),
            offset: 0.0,
        };
        let mut out = HalfSpaces {
            facets: [zero; MAX_FACETS],
            count: 0,
            depths: [zero; 2],
            depth_count: 0,
            mixed: [None; MAX_FACETS],
            mixed_count: 0,
        };
        for r in &ratios {
            if !out.depths().iter().any(|d| d.same_as(&r.denominator)) {
                if out.depth_count == out.depths.len() {
                    return None;
                }
                out.depths[out.depth_count] = r.denominator;
                out.depth_count += 1;
            }
        }
        for f in self.image_facets().as_slice() {
            // The facet's coordinates grouped by depth: Σ_i w_i ℓ_i per group.
            let mut groups: [Option<(Affine<N>, Affine<N>)>; 2] = [None; 2];
            for (i, r) in ratios.iter().enumerate() {
                if f.weights[i] == 0.0 {
                    continue;
                }
                let slot = groups
                    .iter()
                    .position(|g| g.is_none_or(|(_, d)| d.same_as(&r.denominator)))?;
                let (h, _) = groups[slot].get_or_insert((zero, r.denominator));
                *h = h.scaled_sum(f.weights[i], &r.numerator);
            }
            let offset = f.offset - need * f.weights.norm();
            match groups {
                [Some((h, d)), None] => {
                    out.facets[out.count] = h.scaled_sum(offset, &d);
                    out.count += 1;
                }
                [Some((h1, d1)), Some((h2, d2))] => {
                    out.mixed[out.mixed_count] = Some(MixedFacet {
                        first: Ratio {
                            numerator: h1.scaled_sum(offset, &d1),
                            denominator: d1,
                        },
                        second: Ratio {
                            numerator: h2,
                            denominator: d2,
                        },
                        norm: f.weights.norm(),
                    });
                    out.mixed_count += 1;
                }
                _ => return None,
            }
        }
        Some(out)
    }
}

/// Camera i's image as `a/b` with `(a, b) = R x + t`.
fn planar_ratio(camera: &PlanarCamera) -> Ratio<2> {
    let r = camera.cam_from_world.rotation();
    let t = camera.cam_from_world.translation();
    Ratio {
        numerator: Affine {
            linear: Vec2::new(r[(0, 0)], r[(0, 1)]),
            offset: t[0],
        },
        denominator: Affine {
            linear: Vec2::new(r[(1, 0)], r[(1, 1)]),
            offset: t[1],
        },
    }
}

/// A camera map whose image coordinates are ratios of affine functions of
/// the task-space point, `y_i = ℓ_i(x) / d_i(x)` (every rig the library
/// builds: the module doc's table). With it, the pullback of any
/// [`PolytopeNf`] is a [`SafeImage`].
pub trait AffineRatios<const N: usize>: CameraMap<N> {
    /// Each image coordinate as `y_i = ℓ_i(x) / d_i(x)`.
    fn image_ratios(&self) -> [Ratio<N>; N];
}

impl AffineRatios<2> for Rig {
    fn image_ratios(&self) -> [Ratio<2>; 2] {
        self.cameras().map(|c| planar_ratio(&c))
    }
}

impl AffineRatios<3> for StereoRig {
    /// `y = ((X − δ/2)/Z, (X + δ/2)/Z, Y/Z)` with `(X, Y, Z) = Rᵀ (x − p)`,
    /// affine in the world point `x`.
    fn image_ratios(&self) -> [Ratio<3>; 3] {
        let origin = self.to_rig(Vec3::zeros());
        let row = |k: usize| {
            let linear = Vec3::from_fn(|j, _| self.to_rig(Vec3::ith(j, 1.0))[k] - origin[k]);
            Affine {
                linear,
                offset: origin[k],
            }
        };
        let (x, y, z) = (row(0), row(1), row(2));
        let half = 0.5 * self.baseline();
        let shifted = |by: Real| Affine {
            linear: x.linear,
            offset: x.offset + by,
        };
        [
            Ratio {
                numerator: shifted(-half),
                denominator: z,
            },
            Ratio {
                numerator: shifted(half),
                denominator: z,
            },
            Ratio {
                numerator: y,
                denominator: z,
            },
        ]
    }
}

impl<const N: usize, F: PolytopeNf<N>, C: AffineRatios<N>> SafeImage<N> for Pullback<F, C, N> {
    fn triangulate(&self, y: VecN<N>) -> Option<VecN<N>> {
        self.rig().triangulate(y).ok()
    }
    fn distance(&self, x: VecN<N>) -> Real {
        match self.rig().image(x) {
            Ok(y) => self.image_nf().boundary_distance(&y),
            Err(_) => Real::NEG_INFINITY,
        }
    }
    fn value(&self, x: VecN<N>) -> Result<Real, Error> {
        Pullback::value(self, x)
    }
    fn gradient(&self, x: VecN<N>) -> Result<VecN<N>, Error> {
        Pullback::gradient(self, x)
    }
    fn image_ratios(&self) -> [Ratio<N>; N] {
        self.rig().image_ratios()
    }
    fn image_facets(&self) -> ImageFacets<N> {
        self.image_nf().facets()
    }
    fn value_bound(&self, lo: VecN<N>, hi: VecN<N>) -> Real {
        self.image_nf().value_bound(lo, hi)
    }
}
