//! The log reader replay uses, on arbitrary bytes (after the MCAP magic, so that the records
//! themselves are fuzzed): an error or a log cut short, never a panic.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend_from_slice(data);
    let _ = wire::log::parse_log(&bytes, std::path::Path::new("fuzz.mcap"));
});
