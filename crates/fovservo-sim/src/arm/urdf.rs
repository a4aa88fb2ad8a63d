//! A [`SerialChain`] from a URDF (parsed with `urdf-rs`).
//!
//! The chain is the path of joints from a root link to a tip link. Its
//! revolute (or continuous) joints are the chain's joints; fixed joints on
//! the path fold into the next joint's origin. Every other link of the tree
//! (a gripper, fingers, a tool frame) is rigidly attached to the nearest
//! moving link above it, with the joints in between **locked at 0** (a
//! prismatic finger at its closed position); its mass properties join that
//! link's by the parallel-axis theorem. Links above the first joint are
//! part of the fixed base and carry no dynamics.

use std::collections::HashMap;

use fovservo::stereo::{Mat3, Vec3};

use super::chain::{Inertial, Link, SerialChain, Transform};

/// Why a URDF did not give a chain.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UrdfError {
    /// The text is not a URDF urdf-rs can read.
    #[error("the URDF could not be parsed: {0}")]
    Parse(String),
    /// A link named in the request is not in the file.
    #[error("the URDF has no link named `{0}`")]
    NoSuchLink(String),
    /// The tip is not below the root.
    #[error("link `{tip}` is not below link `{root}` in the URDF's tree")]
    NotBelow {
        /// The root asked for.
        root: String,
        /// The tip asked for.
        tip: String,
    },
    /// A joint on the path is neither revolute, continuous nor fixed.
    #[error(
        "joint `{joint}` on the chain is {kind}; the chain allows revolute, continuous and fixed joints only"
    )]
    UnsupportedJoint {
        /// The joint.
        joint: String,
        /// Its type.
        kind: String,
    },
    /// The path has a different number of moving joints than asked for.
    #[error("the chain from `{root}` to `{tip}` has {found} revolute joints, the model needs {expected}")]
    JointCount {
        /// Root.
        root: String,
        /// Tip.
        tip: String,
        /// Found.
        found: usize,
        /// Needed.
        expected: usize,
    },
    /// A number in the file is unusable.
    #[error("{what} of `{name}` is {value}; it must be {allowed}")]
    BadValue {
        /// Which quantity.
        what: &'static str,
        /// The link or joint.
        name: String,
        /// The value.
        value: f64,
        /// What is allowed.
        allowed: &'static str,
    },
}

/// One chain joint's limits as the URDF gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit \[rad\].
    pub lower: f64,
    /// Upper position limit \[rad\].
    pub upper: f64,
    /// Torque limit \[N m\].
    pub effort: f64,
    /// Speed limit \[rad/s\].
    pub velocity: f64,
}

/// The chain and, per joint, its name and limits.
#[derive(Debug, Clone, PartialEq)]
pub struct ParsedChain<const D: usize> {
    /// Kinematics and dynamics.
    pub chain: SerialChain<D>,
    /// The chain's joint names, base to tip.
    pub joint_names: Vec<String>,
    /// The chain's joint limits.
    pub limits: [JointLimits; D],
}

fn pose(p: &urdf_rs::Pose) -> Transform {
    Transform::from_xyz_rpy(p.xyz.0, p.rpy.0)
}

fn inertial_of(link: &urdf_rs::Link) -> Result<Inertial, UrdfError> {
    let i = &link.inertial;
    let m = i.mass.value;
    if !(m.is_finite() && m >= 0.0) {
        return Err(UrdfError::BadValue {
            what: "the mass",
            name: link.name.clone(),
            value: m,
            allowed: "finite and ≥ 0",
        });
    }
    let t = &i.inertia;
    let inertia = Mat3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    if let Some(v) = inertia.iter().find(|v| !v.is_finite()) {
        return Err(UrdfError::BadValue {
            what: "an inertia entry",
            name: link.name.clone(),
            value: *v,
            allowed: "finite",
        });
    }
    let body = Inertial {
        mass: m,
        com: Vec3::zeros(),
        inertia,
    };
    Ok(body.transformed(&pose(&i.origin)))
}

/// The chain of `D` revolute joints from `root` to `tip` in a URDF text,
/// on a base at the world origin, under `gravity`.
///
/// # Errors
/// [`UrdfError`] naming the link, joint or value at fault.
pub fn chain_from_urdf<const D: usize>(
    text: &str,
    root: &str,
    tip: &str,
    gravity: Vec3,
) -> Result<ParsedChain<D>, UrdfError> {
    let robot = urdf_rs::read_from_string(text).map_err(|e| UrdfError::Parse(e.to_string()))?;
    let links: HashMap<&str, &urdf_rs::Link> = robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    for name in [root, tip] {
        if !links.contains_key(name) {
            return Err(UrdfError::NoSuchLink(name.to_string()));
        }
    }
    let parent_joint: HashMap<&str, &urdf_rs::Joint> =
        robot.joints.iter().map(|j| (j.child.link.as_str(), j)).collect();

    // The path root → tip.
    let mut path = Vec::new();
    let mut at = tip;
    while at != root {
        let Some(j) = parent_joint.get(at) else {
            return Err(UrdfError::NotBelow {
                root: root.to_string(),
                tip: tip.to_string(),
            });
        };
        path.push(*j);
        at = j.parent.link.as_str();
    }
    path.reverse();

    let moving: Vec<&urdf_rs::Joint> = path
        .iter()
        .copied()
        .filter(|j| !matches!(j.joint_type, urdf_rs::JointType::Fixed))
        .collect();
    for j in &moving {
        if !matches!(
            j.joint_type,
            urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous
        ) {
            return Err(UrdfError::UnsupportedJoint {
                joint: j.name.clone(),
                kind: format!("{:?}", j.joint_type).to_lowercase(),
            });
        }
    }
    if moving.len() != D {
        return Err(UrdfError::JointCount {
            root: root.to_string(),
            tip: tip.to_string(),
            found: moving.len(),
            expected: D,
        });
    }
    // Which chain link each moving joint's child is.
    let index_of_child: HashMap<&str, usize> = moving
        .iter()
        .enumerate()
        .map(|(i, j)| (j.child.link.as_str(), i))
        .collect();

    // Joint origins: fixed joints on the path fold into the next joint.
    let mut chain_links = [Link {
        origin: Transform::identity(),
        axis: Vec3::z(),
        inertial: Inertial::zero(),
    }; D];
    let mut limits = [JointLimits {
        lower: f64::NEG_INFINITY,
        upper: f64::INFINITY,
        effort: f64::INFINITY,
        velocity: f64::INFINITY,
    }; D];
    let mut pending = Transform::identity();
    let mut k = 0;
    for j in &path {
        let origin = pending.compose(&pose(&j.origin));
        if matches!(j.joint_type, urdf_rs::JointType::Fixed) {
            pending = origin;
            continue;
        }
        let a = Vec3::new(j.axis.xyz.0[0], j.axis.xyz.0[1], j.axis.xyz.0[2]);
        let n = a.norm();
        if !(n.is_finite() && n > 0.0) {
            return Err(UrdfError::BadValue {
                what: "the axis length",
                name: j.name.clone(),
                value: n,
                allowed: "finite and > 0",
            });
        }
        chain_links[k].origin = origin;
        chain_links[k].axis = a / n;
        let l = &j.limit;
        limits[k] = if matches!(j.joint_type, urdf_rs::JointType::Continuous) {
            JointLimits {
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                effort: l.effort,
                velocity: l.velocity,
            }
        } else {
            if !(l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper) {
                return Err(UrdfError::BadValue {
                    what: "the limit span upper − lower",
                    name: j.name.clone(),
                    value: l.upper - l.lower,
                    allowed: "finite and > 0",
                });
            }
            JointLimits {
                lower: l.lower,
                upper: l.upper,
                effort: l.effort,
                velocity: l.velocity,
            }
        };
        pending = Transform::identity();
        k += 1;
    }

    // Every link's mass joins the nearest moving link above it.
    for link in &robot.links {
        let mut offset = Transform::identity();
        let mut at = link.name.as_str();
        let owner = loop {
            if let Some(&i) = index_of_child.get(at) {
                break Some(i);
            }
            match parent_joint.get(at) {
                Some(j) => {
                    offset = pose(&j.origin).compose(&offset);
                    at = j.parent.link.as_str();
                }
                None => break None,
            }
        };
        if let Some(i) = owner {
            let body = inertial_of(link)?.transformed(&offset);
            chain_links[i].inertial = chain_links[i].inertial.combined(&body);
        }
    }

    Ok(ParsedChain {
        chain: SerialChain {
            base: Transform::identity(),
            links: chain_links,
            gravity,
        },
        joint_names: moving.iter().map(|j| j.name.clone()).collect(),
        limits,
    })
}
