//! The embedded font: DejaVu Sans 2.37 (`report/assets/DejaVuSans.ttf`, Bitstream Vera and Arev
//! licences in `report/assets/LICENSE-DejaVu.txt`), registered with `plotters` as its
//! `sans-serif` family so text renders on headless machines without system fonts.

use std::sync::OnceLock;

use plotters::style::FontStyle;

/// The TrueType bytes of DejaVu Sans, compiled into the library.
pub const DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The font family name every text style in this crate uses.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers [`DEJAVU_SANS`] as `sans-serif` (all styles fall back to it) once per process;
/// `false` if `plotters` rejected the font, which would be a broken build.
pub fn ensure_registered() -> bool {
    static REGISTERED: OnceLock<bool> = OnceLock::new();
    *REGISTERED.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS).is_ok()
    })
}
