//! Pictures (plotters): learning curves, ProMP bands, trajectories, arm postures
//! and task scenes. PNG or SVG is chosen by the file extension; a shipped
//! DejaVu Sans font is registered once, so no system font is needed.

pub mod arm;
pub mod curves;
pub mod font;
pub mod promp;
pub mod scenes;
pub mod trajectories;
