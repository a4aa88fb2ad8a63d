//! Serial arms in 3-D: a revolute chain's kinematics and dynamics
//! ([`chain`]), read from a URDF ([`urdf`]), the Franka Emika Panda
//! ([`panda`]) and its eye-to-hand stereo servo ([`servo`]).

pub mod chain;
pub mod panda;
pub mod urdf;

pub use chain::SerialChain;
pub use panda::Panda;
pub mod law;
pub mod preset;
pub mod servo;
pub mod sim;
