//! Scenario parsing and validation: any text is a scenario or an error.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(scenario) = fovservo_sim::Scenario::from_toml(text) {
        if let Ok(sim) = scenario.simulation() {
            // Build the loop and the first command; runs are not integrated
            // here (a valid scenario may ask for hours of simulated time).
            let lp = sim.closed_loop();
            for start in sim.starts.iter().take(4) {
                assert!(lp.rig().image(start.point).is_ok(), "a validated start must be visible");
            }
        }
    }
});
