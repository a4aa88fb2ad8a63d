//! `[nav]` and `[goal]`: the navigation function on the rig's safe image
//! set and the goal it has its minimum at (chain and box NFs on planar rigs,
//! the chain on image space alone, the prism NF on the stereo pair).

use fovservo::stereo::{PrismNf, StereoRig, Vec3};
use fovservo::{BoxNf, ChainNf, Mat2, Pullback, Rig, RigKind, Vec2, VecN};

use super::file::{GoalSection, NavSection, ScenarioFile};
use super::model::{ChainModel, Model, IMAGE_CHAIN_MAX};
use super::values::{
    core_err, err, first_unused, pair, positive, required, short, unused, unused_any, unused_rows, vector,
};
use super::ScenarioError;

/// The NF used for metrics when a classical scenario has no `[nav]`: the
/// chain NF with k = 4 and a collar of 5% of the FOV width (at most half the
/// goal's disparity) on a parallel rig, the box NF with K = I otherwise.
pub(crate) fn default_nav(file: &ScenarioFile, rig: &Rig, goal: &[f64]) -> Result<NavSection, ScenarioError> {
    let classical = file.controller.as_ref().is_some_and(|c| c.kind != "nf");
    if !classical {
        return Err(ScenarioError::new(
            "nav",
            "is missing: add a [nav] table (kind = \"chain\" with k and collar for a parallel rig, kind = \"box\" otherwise); \
             only a classical controller may omit it",
        ));
    }
    let empty = NavSection {
        kind: String::new(),
        k: None,
        collar: None,
        lower: None,
        upper: None,
        collars: None,
        gain: None,
        form: None,
    };
    Ok(match rig.kind() {
        RigKind::Parallel { .. } => {
            let f = rig.camera(0).fov;
            let disparity = match goal {
                [a, b] => b - a,
                _ => f.width(),
            };
            NavSection {
                kind: "chain".into(),
                k: Some(4.0),
                collar: Some((0.05 * f.width()).min(0.5 * disparity).max(f64::MIN_POSITIVE)),
                ..empty
            }
        }
        _ => NavSection {
            kind: "box".into(),
            ..empty
        },
    })
}

/// The NF's form (`nav.form`) and its exponent `nav.k`, which the chain
/// and prism NFs require, in that order; `allowed` says what k may be.
fn form_and_exponent(nav: &NavSection, allowed: &str) -> Result<(fovservo::Form, f64), ScenarioError> {
    let form = nav.form()?;
    let k = required("nav.k", nav.k, allowed)?;
    Ok((form, k))
}

pub(crate) fn planar_goal(g: &GoalSection, rig: Option<&Rig>) -> Result<Vec<f64>, ScenarioError> {
    match (&g.image, &g.point, rig) {
        (Some(_), Some(_), _) => Err(ScenarioError::new(
            "goal.point",
            "give either goal.image or goal.point, not both",
        )),
        (Some(y), None, _) => {
            if let Some(bad) = y.iter().find(|v| !v.is_finite()) {
                return Err(ScenarioError::new(
                    "goal.image",
                    format!("{bad} is not a finite number"),
                ));
            }
            Ok(y.clone())
        }
        (None, Some(_), None) => Err(ScenarioError::new(
            "goal.point",
            "a world point needs a [rig] to be imaged; give goal.image instead",
        )),
        (None, Some(p), Some(rig)) => {
            let [x1, x2] = pair("goal.point", p, "[x1, x2] [m]")?;
            let x = Vec2::new(x1, x2);
            rig.visibility(x)
                .map_err(|u| ScenarioError::new("goal.point", format!("{p:?} is not visible: {u}")))?;
            let y = rig
                .image(x)
                .map_err(|u| ScenarioError::new("goal.point", format!("{p:?}: {u}")))?;
            Ok(vec![y[0], y[1]])
        }
        (None, None, _) => Err(ScenarioError::new(
            "goal.image",
            "is missing: give goal.image = [y1, y2] (normalised image coordinates) or goal.point = [x1, x2]",
        )),
    }
}

pub(crate) fn rig_nav(rig: Rig, nav: &NavSection, goal: &[f64]) -> Result<Model, ScenarioError> {
    let [g1, g2] = pair("goal.image", goal, "[y1, y2] for a rig")?;
    let goal = Vec2::new(g1, g2);
    first_unused(&unused_rows!["nav", nav;
        lower => "with a [rig] (the FOV gives the limits)",
        upper => "with a [rig] (the FOV gives the limits)",
        collars => "with a [rig]; use nav.collar",
    ])?;
    let goal_err =
        |e: fovservo::Error| ScenarioError::new("goal.image", format!("{:?} is not allowed: {e}", [g1, g2]));
    // The constructor's GoalNotInside in the NF's own words.
    let goal_named =
        |e: fovservo::Error, name: &dyn Fn(usize, &mut dyn std::fmt::Write) -> std::fmt::Result| {
            let mut s = String::new();
            let _ = fovservo::nav::write_violation_with(name, &e, &mut s);
            ScenarioError::new("goal.image", format!("{:?} is not allowed: {s}", [g1, g2]))
        };
    match (nav.kind.as_str(), rig.kind()) {
        ("chain", RigKind::Parallel { .. }) => {
            unused("nav.gain", nav.gain.is_some(), "by the chain NF")?;
            let (form, k) = form_and_exponent(
                nav,
                "the chain exponent, a number > 3.5 (form = \"affine\": ≥ 1.5)",
            )?;
            let collar = required(
                "nav.collar",
                nav.collar,
                "ρ, the smallest disparity y2 − y1 allowed, a number > 0 (depth ≤ baseline/ρ)",
            )?;
            if !(collar.is_finite() && collar > 0.0) {
                return Err(ScenarioError::new(
                    "nav.collar",
                    format!(
                        "{collar} is not allowed: the collar must be > 0, or the safe set is not compact"
                    ),
                ));
            }
            let f = rig.camera(0).fov;
            let nf = ChainNf::<2>::with_form(f.min(), f.max(), &[0.0, collar, 0.0], k, goal, form).map_err(
                |e| match e {
                    fovservo::Error::ExponentTooSmall { .. }
                    | fovservo::Error::AffineExponentTooSmall { .. }
                    | fovservo::Error::NonFinite { name: "k", .. } => core_err("nav.k", k, e),
                    fovservo::Error::GoalNotInside { .. } => goal_named(e, &|i, out| {
                        ChainNf::<2>::write_constraint_for(f.min(), f.max(), &[0.0, collar, 0.0], i, out)
                    }),
                    _ => core_err("nav.collar", collar, e),
                },
            )?;
            Pullback::new(rig, nf).map(Model::ParallelChain).map_err(goal_err)
        }
        ("chain", _) => Err(ScenarioError::new(
            "nav.kind",
            "\"chain\" is for the parallel rig, whose image is the triangle y_min ≤ y1 < y2 ≤ y_max; \
             orthogonal and general rigs image onto a box: use kind = \"box\"",
        )),
        ("box", RigKind::Parallel { .. }) => Err(ScenarioError::new(
            "nav.kind",
            "\"box\" needs a rig whose visible set is a compact quadrilateral; the parallel rig's is an \
             unbounded cone: use kind = \"chain\"",
        )),
        ("box", _) => {
            let form = nav.form()?;
            first_unused(&unused_rows!["nav", nav;
                k if form == fovservo::Form::Paper
                    => "by the paper's box NF (eq. 2.21; form = \"affine\" takes k ≥ 2)",
                collar => "by the box NF",
            ])?;
            let hyp = rig.visible_set().hypothesis();
            if !hyp.all() {
                let mut failed = Vec::new();
                if !hyp.compact {
                    failed.push("the visible set is not compact");
                }
                if !hyp.ray_corner_quadrilateral {
                    failed
                        .push("its corners are not the four crossings of a camera-1 ray with a camera-2 ray");
                }
                if !hyp.baseline_misses {
                    failed.push("the line through both pinholes meets it");
                }
                return Err(ScenarioError::new(
                    "rig",
                    format!(
                        "this rig does not satisfy the hypotheses of Conjecture 2.1 ({}), so the box NF \
                         is not a navigation function on its visible set",
                        failed.join("; ")
                    ),
                ));
            }
            let k = nav.gain.unwrap_or([[1.0, 0.0], [0.0, 1.0]]);
            if let Some(v) = k.iter().flatten().find(|v| !v.is_finite() || v.abs() > 1e6) {
                return Err(ScenarioError::new(
                    "nav.gain",
                    format!(
                        "{} is not allowed: every entry must be a finite number of magnitude at most 1e6 \
                         (beyond that, f64 arithmetic loses the NF's other terms)",
                        short(*v)
                    ),
                ));
            }
            let gain = Mat2::new(k[0][0], k[0][1], k[1][0], k[1][1]);
            let [f1, f2] = rig.fovs();
            let (lo, hi) = ([f1.min(), f2.min()], [f1.max(), f2.max()]);
            let nf = match form {
                fovservo::Form::Paper => BoxNf::new(lo, hi, gain, goal),
                fovservo::Form::Affine => {
                    let exponent = required("nav.k", nav.k, "the affine box NF's exponent, a number ≥ 2")?;
                    BoxNf::affine(lo, hi, gain, exponent, goal)
                }
            }
            .map_err(|e| match e {
                fovservo::Error::GoalNotInside { .. } => {
                    goal_named(e, &|i, out| BoxNf::write_limit(lo, hi, i, out))
                }
                fovservo::Error::AffineExponentTooSmall { k, .. }
                | fovservo::Error::NonFinite { name: "k", value: k } => core_err("nav.k", k, e),
                _ => core_err("nav.gain", format!("{k:?}"), e),
            })?;
            Pullback::new(rig, nf).map(Model::RigBox).map_err(goal_err)
        }
        (other, _) => Err(ScenarioError::new(
            "nav.kind",
            format!("\"{other}\" is not an NF kind; use \"chain\" or \"box\""),
        )),
    }
}

pub(crate) fn image_chain(nav: &NavSection, goal: &[f64]) -> Result<Model, ScenarioError> {
    if nav.kind != "chain" {
        return Err(ScenarioError::new(
            "nav.kind",
            format!(
                "\"{}\" without a [rig] is not supported; an image-space NF alone must be kind = \"chain\" \
                 (with lower, upper, collars, k)",
                nav.kind
            ),
        ));
    }
    first_unused(&unused_rows!["nav", nav;
        collar => "without a [rig]; give nav.collars = [ρ_0, ..., ρ_n]",
        gain => "by the chain NF",
    ])?;
    let lower = required("nav.lower", nav.lower, "y_0, the chain's lower end")?;
    let upper = required("nav.upper", nav.upper, "y_{n+1}, the chain's upper end")?;
    let (form, k) = form_and_exponent(
        nav,
        "the chain exponent, a number > (2n + 3)/2 (form = \"affine\": ≥ (n + 1)/2)",
    )?;
    let collars = nav
        .collars
        .as_deref()
        .ok_or_else(|| ScenarioError::new("nav.collars", "is missing: [ρ_0, ..., ρ_n], n + 1 numbers ≥ 0"))?;
    let n = goal.len();
    if n == 0 || n > IMAGE_CHAIN_MAX {
        return Err(ScenarioError::new(
            "goal.image",
            format!("has {n} numbers; the chain dimension n must be 1 to {IMAGE_CHAIN_MAX}"),
        ));
    }
    if collars.len() != n + 1 {
        return Err(ScenarioError::new(
            "nav.collars",
            format!(
                "has {} numbers; with a goal of n = {n} numbers it needs n + 1 = {}",
                collars.len(),
                n + 1
            ),
        ));
    }
    fn make<const N: usize>(
        lower: f64,
        upper: f64,
        collars: &[f64],
        k: f64,
        goal: &[f64],
        form: fovservo::Form,
    ) -> Result<ChainNf<N>, ScenarioError> {
        ChainNf::<N>::with_form(lower, upper, collars, k, VecN::<N>::from_column_slice(goal), form).map_err(
            |e| {
                let key = match e {
                    fovservo::Error::ExponentTooSmall { .. }
                    | fovservo::Error::AffineExponentTooSmall { .. } => "nav.k",
                    fovservo::Error::GoalNotInside { .. } => "goal.image",
                    fovservo::Error::NotPositive { .. } => "nav.collars",
                    fovservo::Error::EmptyRange {
                        name: "[lower, upper]",
                        ..
                    } => "nav.lower",
                    fovservo::Error::EmptyRange { .. } => "nav.collars",
                    _ => "nav",
                };
                // Writing into a String cannot fail.
                let mut why = String::new();
                let name = |i, out: &mut dyn std::fmt::Write| {
                    ChainNf::<N>::write_constraint_for(lower, upper, collars, i, out)
                };
                let _ = fovservo::nav::write_violation_with(&name, &e, &mut why);
                ScenarioError::new(key, format!("is not allowed: {why}"))
            },
        )
    }
    let m = match n {
        1 => ChainModel::N1(make(lower, upper, collars, k, goal, form)?),
        2 => ChainModel::N2(make(lower, upper, collars, k, goal, form)?),
        3 => ChainModel::N3(make(lower, upper, collars, k, goal, form)?),
        4 => ChainModel::N4(make(lower, upper, collars, k, goal, form)?),
        5 => ChainModel::N5(make(lower, upper, collars, k, goal, form)?),
        _ => ChainModel::N6(make(lower, upper, collars, k, goal, form)?),
    };
    Ok(Model::ImageChain(m))
}

/// The NF used for metrics when a classical stereo scenario has no
/// `[nav]`: the prism NF with k = 6 and a collar of 5% of the column width
/// (at most half the goal's disparity).
pub(crate) fn stereo_nav(
    file: &ScenarioFile,
    rig: &StereoRig,
    goal: Vec3,
) -> Result<NavSection, ScenarioError> {
    let classical = file.controller.as_ref().is_some_and(|c| c.kind != "nf");
    match (&file.nav, classical) {
        (Some(n), _) => Ok(n.clone()),
        (None, true) => Ok(NavSection {
            kind: "prism".into(),
            k: Some(6.0),
            collar: Some((0.05 * rig.columns().width()).min(0.5 * (goal[1] - goal[0])).max(1e-9)),
            lower: None,
            upper: None,
            collars: None,
            gain: None,
            form: None,
        }),
        (None, false) => Err(err(
            "nav",
            "is missing: add [nav] with kind = \"prism\", k (≥ 5) and collar; only a classical controller may omit it",
        )),
    }
}

pub(crate) fn prism_nf(nav: &NavSection, rig: &StereoRig, goal: Vec3) -> Result<PrismNf, ScenarioError> {
    if nav.kind != "prism" {
        return Err(err(
            "nav.kind",
            format!("\"{}\" is not allowed for a stereo rig: use \"prism\"", nav.kind),
        ));
    }
    unused_any(
        &[
            ("nav.lower", nav.lower.is_some()),
            ("nav.upper", nav.upper.is_some()),
            ("nav.collars", nav.collars.is_some()),
            ("nav.gain", nav.gain.is_some()),
        ],
        "by the prism NF (it takes k and collar)",
    )?;
    let (form, k) = form_and_exponent(
        nav,
        "the exponent k, a number ≥ 5 (form = \"affine\": ≥ 2.5; the prism NF's proof needs it)",
    )?;
    if form == fovservo::Form::Affine && !(k.is_finite() && k >= 2.5) {
        return Err(err(
            "nav.k",
            format!(
                "{k} is not allowed: the affine prism NF needs k ≥ 2.5 (β has 5 affine factors; the proof that \
                 the goal is the only critical point needs k ≥ 5/2)"
            ),
        ));
    }
    if form == fovservo::Form::Paper && !(k.is_finite() && k >= 5.0) {
        return Err(err(
            "nav.k",
            format!(
                "{k} is not allowed: it must be ≥ 5 (β has 10 affine factors; the proof that the goal is the \
                 only critical point needs k ≥ 10/2)"
            ),
        ));
    }
    let collar = required(
        "nav.collar",
        nav.collar,
        "ρ > 0, the smallest disparity y2 − y1 allowed (depth ≤ δ/ρ)",
    )?;
    let collar = positive("nav.collar", collar)?;
    PrismNf::with_form(rig.columns(), rig.rows(), collar, k, goal, form).map_err(|e| match e {
        fovservo::Error::GoalNotInside { constraint, slack } => {
            let mut what = String::new();
            let (c, r) = (rig.columns(), rig.rows());
            // Writing into a String cannot fail.
            let _ = PrismNf::write_facet((c.min(), c.max()), (r.min(), r.max()), collar, constraint, &mut what);
            err(
                "goal",
                format!(
                    "the goal image [{}, {}, {}] is not strictly inside the prism: it violates {what} by {}{}",
                    goal[0],
                    goal[1],
                    goal[2],
                    -slack,
                    if constraint == 1 {
                        format!(
                            " (its depth δ/(y2 − y1) = {} m exceeds δ/collar = {} m)",
                            rig.baseline() / (goal[1] - goal[0]),
                            rig.baseline() / collar
                        )
                    } else {
                        String::new()
                    }
                ),
            )
        }
        e => err("nav.collar", format!("{collar} is not allowed: {e}")),
    })
}

pub(crate) fn stereo_goal(file: &ScenarioFile, rig: &StereoRig) -> Result<Vec3, ScenarioError> {
    match (&file.goal.image, &file.goal.point) {
        (Some(y), None) => vector::<3>("goal.image", y),
        (None, Some(p)) => {
            let x = vector::<3>("goal.point", p)?;
            rig.visibility(x)
                .map_err(|u| err("goal.point", format!("{p:?} is not visible: {u}")))?;
            rig.image(x).map_err(|u| err("goal.point", u.to_string()))
        }
        (Some(_), Some(_)) => Err(err(
            "goal.point",
            "give either goal.image or goal.point, not both",
        )),
        (None, None) => Err(err(
            "goal.image",
            "is missing: give image = [y1, y2, y3] or point = [x, y, z]",
        )),
    }
}
