//! `fovservo scenarios [show NAME]`.

use std::process::ExitCode;

use fovservo_sim::presets;

use crate::output::{fail, finish, EXIT_INVALID};

/// Arguments of `fovservo scenarios`.
#[derive(clap::Args)]
#[command(after_help = "Examples:\n  fovservo scenarios\n  fovservo scenarios show paper-case1 > my.toml")]
pub struct Args {
    #[command(subcommand)]
    action: Option<Action>,
}

#[derive(clap::Subcommand)]
enum Action {
    /// Print a preset's TOML (redirect it to a file to start your own).
    Show {
        /// The preset's name (see `fovservo scenarios`).
        name: String,
    },
}

/// Runs the subcommand.
pub fn run(args: Args) -> ExitCode {
    let text = match args.action {
        None => {
            let mut rows: Vec<(&str, String)> = presets::names()
                .iter()
                .map(|&name| (name, presets::description(name).unwrap_or_default()))
                .collect();
            rows.extend(
                crate::cmd::panda::DESCRIPTIONS
                    .iter()
                    .map(|&(n, d)| (n, d.to_string())),
            );
            // The names' column as wide as the longest name.
            let w = rows.iter().map(|(n, _)| n.chars().count()).max().unwrap_or(0);
            let mut s = String::from("Built-in scenarios (fovservo scenarios show NAME prints one):\n");
            for (name, d) in rows {
                s.push_str(&format!("  {name:<w$} {d}\n"));
            }
            s
        }
        Some(Action::Show { name }) if crate::cmd::panda::is_preset(&name) => {
            match crate::cmd::panda::show(&name) {
                Ok(text) => text,
                Err(code) => return code,
            }
        }
        Some(Action::Show { name }) => match presets::get(&name) {
            Some(src) => with_goal_point(src),
            None => {
                return fail(
                    format!(
                        "no preset named {name:?}; the presets are: {}",
                        presets::names().join(", ")
                    ),
                    EXIT_INVALID,
                )
            }
        },
    };
    finish(&text, ExitCode::SUCCESS)
}

/// A preset's TOML with its goal as a world point (`goal.point`, which a
/// user can read and edit) where the preset gives the goal image on a rig:
/// the point is the goal image triangulated, printed with the fewest digits
/// whose image is the preset's goal image to 1e-12.
pub fn with_goal_point(src: &str) -> String {
    let Ok(fovservo_sim::AnyScenario::Planar(sc)) = fovservo_sim::AnyScenario::from_toml(src) else {
        return src.to_string();
    };
    let (Some(rig), Some(goal), Some(image)) = (sc.model.rig(), sc.model.goal_point(), sc.model.goal_image())
    else {
        return src.to_string();
    };
    // The point with the fewest significant digits that still images to y*.
    let Some(text) = (3..=17).find_map(|digits| {
        let round = |v: f64| format!("{v:.*e}", digits - 1).parse::<f64>().unwrap_or(v);
        let p = fovservo::Vec2::new(round(goal[0]), round(goal[1]));
        let back = rig.image(p).ok()?;
        ((back - image).norm() <= 1e-12).then(|| format!("[{:?}, {:?}]", p[0], p[1]))
    }) else {
        return src.to_string();
    };
    let mut in_goal = false;
    let mut out = String::with_capacity(src.len() + 100);
    for line in src.lines() {
        let t = line.trim_start();
        if t.starts_with('[') {
            in_goal = t.starts_with("[goal]");
        }
        if in_goal && t.starts_with("image") && t[5..].trim_start().starts_with('=') {
            out.push_str(&format!(
                "point = {text}   # the goal as a world point [m]; its image y* = [{}, {}] (or give image = [y1*, y2*] instead)\n",
                image[0], image[1]
            ));
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}
