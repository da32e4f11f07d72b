//! `parse_storage` (OpenSim `.mot`/`.sto`) on arbitrary UTF-8: it must return without
//! panicking, and whatever parses must write back to text that parses to the same labels,
//! times and values.

#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use sinew_io::storage::{parse_storage, storage_to_string};

fuzz_target!(|text: &str| {
    let Ok(storage) = parse_storage(text, Path::new("fuzz.sto")) else { return };
    let again =
        parse_storage(&storage_to_string(&storage), Path::new("fuzz-copy.sto")).expect("written storage parses");
    assert_eq!(again.labels(), storage.labels());
    assert_eq!(again.time(), storage.time());
    assert_eq!(again.columns(), storage.columns());
    assert_eq!(again.in_degrees(), storage.in_degrees());
});
