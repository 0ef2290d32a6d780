//! Empty: all the work is in build.rs, which packs the FMU.
