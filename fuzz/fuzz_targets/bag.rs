//! The reader of a third party's ROS 2 bag (`vantage run --source BAG`), on arbitrary bytes
//! after the MCAP magic, with no topic named (both passes) and with one: an error or a shorter
//! bag, never a panic. Chunks may be zstd: ruzstd decodes what the fuzzer makes of them.
#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let mut bytes = mcap::MAGIC.to_vec();
    bytes.extend_from_slice(data);
    if let Ok(bag) = wire::log::bag::parse_bag(&bytes, None) {
        for c in &bag.clouds {
            let _ = c.message.xyz();
        }
    }
    let _ = wire::log::bag::parse_bag(&bytes, Some("/points"));
});
