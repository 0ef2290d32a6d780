//! The hybrid powertrain: two inertias, spring-damper, drive, brake and
//! supports, with explicit modes (main session writes this).
