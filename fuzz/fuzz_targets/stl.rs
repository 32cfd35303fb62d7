//! The stl mesh reader on arbitrary bytes: an error, never a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = world::mesh_io::parse_stl(data);
});
