//! `[controller] shield`: the sampled-data shield, for every rig.

use super::file::ControllerSection;
use super::values::{err, non_negative};
use super::ScenarioError;
use crate::closed_loop::Law;

/// What a rig's shield messages say: the shield's name.
pub(crate) struct ShieldWords {
    /// "sampled-data shield" or "stereo shield".
    pub(crate) name: &'static str,
}

/// The planar rigs' words.
pub(crate) const PLANAR: ShieldWords = ShieldWords {
    name: "sampled-data shield",
};

/// The stereo pair's words.
pub(crate) const STEREO: ShieldWords = ShieldWords {
    name: "stereo shield",
};

/// The shield of a scenario: it covers the first-order laws and the NF law
/// on a point mass, with a sampled camera (default on for those NF laws);
/// `error` is the measurement error bound per image coordinate \[normalised\],
/// the default margin. `point_mass`: the plant is a point mass.
///
/// # Errors
/// A [`ScenarioError`] naming the key: the barrier with a sampled camera
/// but without the shield, a margin without the shield, a shield on a law or plant it does not cover
/// or on a continuous camera, a bad margin.
pub(crate) fn build_shield<const N: usize>(
    c: &ControllerSection,
    law: &Law<N>,
    point_mass: bool,
    rate: Option<f64>,
    error: f64,
    words: &ShieldWords,
) -> Result<Option<fovservo::control::Shield>, ScenarioError> {
    let first_order = matches!(law, Law::NfFirst(_) | Law::ClassicalVelocity(_));
    let point_mass_nf = matches!(law, Law::NfSecond(_)) && point_mass;
    let default_on = (matches!(law, Law::NfFirst(_)) || point_mass_nf) && rate.is_some();
    let on = c.shield.unwrap_or(default_on);
    if matches!(law, Law::NfSecond(l) if l.barrier()) && rate.is_some() && !(on && point_mass_nf) {
        // The barrier's level α ψ(1) ≈ 16 α admits speeds a held force
        // carries out of view within a frame; with the shield every held
        // force is checked exactly (each facet along the held parabola, the
        // energy by a proven bound, `fovservo::control::Shield`), without it
        // nothing is.
        return Err(err(
            "controller.barrier",
            format!(
                "is not allowed for a second-order law with a sampled camera {}: the barrier's energy level \
                 (16 α) admits speeds that carry the point out of view within one held frame, and only the {}'s \
                 exact check of every held force (on a point mass) covers that; set shield = true on a point \
                 mass, use a continuous camera, or set barrier = false",
                if point_mass_nf {
                    "without the shield"
                } else {
                    "on this plant"
                },
                words.name
            ),
        ));
    }
    if !on {
        if c.shield_margin.is_some() {
            // A key that cannot apply is refused, whatever its value.
            return Err(err(
                "controller.shield_margin",
                "is not used without the shield (shield = false, or a continuous camera); remove it",
            ));
        }
        return Ok(None);
    }
    if !first_order && !point_mass_nf {
        return Err(err(
            "controller.shield",
            format!(
                "the {} covers first-order laws and the NF law on a point mass; remove it or set shield = false",
                words.name
            ),
        ));
    }
    let Some(rate) = rate else {
        return Err(err(
            "controller.shield",
            "the shield acts on a sampled camera; set camera.rate [Hz], or remove shield (continuous time needs none)",
        ));
    };
    // Default margin: one error bound (the corners of the error box are
    // checked already; this keeps a little room besides).
    let margin = non_negative("controller.shield_margin", c.shield_margin.unwrap_or(error))?;
    fovservo::control::Shield::new(1.0 / rate, error, margin)
        .map(Some)
        .map_err(|e| {
            err(
                "controller.shield_margin",
                format!("{margin} is not allowed: {e}"),
            )
        })
}
