//! The pcd reader on arbitrary bytes: an error, never a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let _ = cloud::io::parse_pcd(data);
});
