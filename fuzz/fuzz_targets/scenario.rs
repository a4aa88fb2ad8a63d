//! Scenario parsing and validation, planar and stereo: any text is a
//! scenario or an error.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match fovservo_sim::AnyScenario::from_toml(text) {
        Ok(fovservo_sim::AnyScenario::Planar(scenario)) => {
            if let Ok(sim) = scenario.simulation() {
                // Build the loop and the first command; runs are not integrated
                // here (a valid scenario may ask for hours of simulated time).
                let lp = sim.closed_loop();
                for start in sim.starts.iter().take(4) {
                    assert!(
                        lp.rig().image(start.point).is_ok(),
                        "a validated start must be visible"
                    );
                }
            }
        }
        Ok(fovservo_sim::AnyScenario::Stereo(scenario)) => {
            if let Ok(sim) = scenario.simulation() {
                let lp = sim.closed_loop();
                let servo = lp.servo();
                for start in sim.starts.iter().take(4) {
                    let y = lp.truth.rig().image(start.point);
                    assert!(y.is_ok(), "a validated start must be visible");
                    if let Ok(y) = y {
                        // The first command is a number or an error, never a panic.
                        let joints = fovservo::Joints {
                            q: start.point,
                            q_dot: start.velocity,
                        };
                        let _ = servo.command_at_image(y, joints);
                    }
                }
            }
        }
        Err(_) => {}
    }
});
