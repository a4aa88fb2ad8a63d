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
                let lp = scenario.closed_loop(&sim);
                for start in sim.starts.iter().take(4) {
                    let y = lp.phi.rig().image(start.point);
                    assert!(y.is_ok(), "a validated start must be visible");
                    if let Ok(y) = y {
                        // The first command is a number or an error, never a panic.
                        let _ = lp.command(y, start.velocity);
                    }
                }
            }
        }
        Err(_) => {}
    }
});
