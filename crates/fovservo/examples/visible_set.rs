//! Prints the visible set of the paper's two rigs and whether they satisfy
//! the hypotheses of Conjecture 2.1.

use fovservo::{Fov, Rig};

fn main() -> Result<(), fovservo::Error> {
    /* Rigs */
    let fov = Fov::new(-0.5, 0.5)?;
    for (name, rig) in [
        ("parallel", Rig::parallel(1.0, fov)?),
        ("orthogonal", Rig::orthogonal(1.0, fov)?),
    ] {
        /* Run */
        let v = rig.visible_set();
        println!(
            "{name}: bounded = {}, hypotheses = {:?}",
            v.is_bounded(),
            v.hypothesis()
        );
        for (x, c) in v.vertices().iter().zip(v.corners()) {
            println!("  vertex ({:.6}, {:.6})  {c:?}", x[0], x[1]);
        }
        if let Some(cone) = v.recession_cone() {
            println!(
                "  unbounded between directions {:?} and {:?}",
                cone.from.as_slice(),
                cone.to.as_slice()
            );
        }
    }
    Ok(())
}
