//! A robot loop around the measurement-first servo: a simulated rectified
//! stereo pair delivers whole-pixel measurements at 30 Hz, one frame late,
//! and the servo turns each frame into a velocity command for a kinematic
//! point (integrated here at 1 kHz). The shield keeps the held commands
//! from carrying the point out of view.
//!
//! `cargo run -p fovservo --example stereo_servo_from_pixels`

use fovservo::control::Shield;
use fovservo::servo::{Joints, PinholeIntrinsics, Pixel, Servo, ServoLaw, StereoCalibration, StereoPixels};
use fovservo::stereo::{PrismNf, StereoPullback, StereoRig, Vec3};
use fovservo::{CameraMap, FirstOrder, Intrinsics, Metric, PointMass};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    /* Rig: two 640×480 px cameras, f = 500 px, 0.2 m apart */
    let axis = |principal: f64, size: f64| Intrinsics::new(500.0, principal, size);
    let camera = PinholeIntrinsics {
        columns: axis(320.0, 640.0)?,
        rows: axis(240.0, 480.0)?,
    };
    let calibration = StereoCalibration::new(camera, camera, Some(2.0))?;
    let (columns, rows) = calibration.limits();
    let rig = StereoRig::new(0.2, columns, rows)?;

    /* Goal: where the point should appear (normalised), 1 m in front */
    let nf = PrismNf::new(columns, rows, 0.05, 6.0, Vec3::new(-0.1, 0.1, 0.05))?;
    let phi = StereoPullback::new(rig, nf)?;

    /* Controller: first-order NF law with the image metric, 0.5 m/s at most,
    shielded for a 30 Hz camera whose pixels are whole (±0.5 px) */
    let rate = 30.0;
    let law = ServoLaw::NfFirst(FirstOrder::new(2.0, Metric::Image, Some(0.5))?.with_barrier(true));
    let shield = Shield::new(1.0 / rate, calibration.normalised_error_bound(0.5), 0.002)?;
    let mut servo =
        Servo::new(phi, calibration, law, PointMass::new(1.0, Vec3::zeros())?).with_shield(Some(shield));

    /* Run: the true point, the camera, the loop */
    let pixels = |x: Vec3| -> Option<StereoPixels> {
        let y = rig.image(x).ok()?;
        let px = |y: f64, principal: f64| (500.0 * y + principal).round();
        Some(StereoPixels {
            right: Pixel {
                u: px(y[0], 320.0),
                v: px(y[2], 240.0),
            },
            left: Pixel {
                u: px(y[1], 320.0),
                v: px(y[2], 240.0),
            },
        })
    };
    let mut x = Vec3::new(0.35, 0.2, 2.5);
    let (dt, steps_per_frame) = (1e-3, 33);
    let mut waiting: Option<(f64, StereoPixels)> = None;
    let mut u = Vec3::zeros();
    let mut worst_margin = f64::INFINITY;
    println!("    t [s]   x [m]                      φ       FOV margin  shield σ");
    for frame in 0..180 {
        let t = frame as f64 * steps_per_frame as f64 * dt;
        // The frame taken one period ago arrives now; this one waits.
        let arrived = waiting.take();
        waiting = pixels(x).map(|p| (t, p));
        if let Some((taken, px)) = arrived {
            match servo.frame(&px, taken, t, Joints::default()) {
                Ok(out) => {
                    u = out.command;
                    if frame % 20 == 0 {
                        let d = out.diagnostics;
                        println!(
                            "{t:9.3}   ({:6.3}, {:6.3}, {:6.3})   {:.4}  {:9.4}  {:.3}",
                            x[0],
                            x[1],
                            x[2],
                            d.phi.unwrap_or(f64::NAN),
                            d.fov_margin,
                            d.shield_factor.unwrap_or(1.0)
                        );
                    }
                }
                Err(dropped) => {
                    println!("{t:9.3}   {dropped}");
                    u = dropped.fallback;
                }
            }
        }
        for _ in 0..steps_per_frame {
            x += u * dt;
            worst_margin = worst_margin.min(
                rig.image(x)
                    .map_or(f64::NEG_INFINITY, |y| rig.min_image_margin(y)),
            );
        }
    }
    let goal = servo.pullback().goal_point();
    println!("goal ({:.3}, {:.3}, {:.3}) m, final error {:.2e} m, smallest FOV margin on the way {worst_margin:.4}", goal[0], goal[1], goal[2], (x - goal).norm());
    assert!(worst_margin > 0.0, "the point left the view");
    Ok(())
}
