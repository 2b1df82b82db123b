//! Inputs found by the cargo-fuzz targets in `fuzz/` (see
//! `docs/reliability.md`, "Fuzzing"), read by the real readers and the real
//! binary: each must give one clear error (exit code 2), never a panic or
//! an abort.

use std::path::PathBuf;

use crate::common::*;
use forensics::source::{self, ReadOptions};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz").join(name)
}

fn salvage() -> ReadOptions {
    let mut o = ReadOptions::default();
    o.salvage = true;
    o
}

/// Reads `name` strictly and with salvage, from memory and through the
/// front door; the strict read must fail with a corrupt-file error naming
/// the file, and `forensics info` must exit 2 with one message.
fn assert_corrupt_mcap(name: &str) {
    let p = data(name);
    let bytes = std::fs::read(&p).unwrap();
    let e = source::mcap::read_bytes(&bytes, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().to_lowercase().contains("mcap"), "{e}");
    // Salvage keeps going past the damage: an error or what was intact.
    let _ = source::mcap::read_bytes(&bytes, &salvage());
    let e = source::read(&p, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains(name), "error does not name the file: {e}");
    let out = bin().arg("info").arg(&p).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(stderr.contains(name) && !stderr.contains("panicked"), "{stderr}");
}

/// `mcap_read`, linear scan (no summary): a record inside a zstd chunk
/// declaring a length of ~2^56 bytes. The mcap crate's `ChunkReader`
/// reserved that much memory before decompressing ("memory allocation of
/// 26388295843849 bytes failed", abort). Now the record length is limited
/// (`record_limit` in src/source/mcap.rs) and the chunk is reported damaged.
#[test]
fn fuzz_mcap_chunk_record_length_oom() {
    assert_corrupt_mcap("mcap-chunk-record-length-oom.mcap");
}

/// `mcap_read`, indexed read (`Summary::stream_chunk`): the first crash,
/// one byte changed in a 3-tag × 200-sample file written by our writer.
#[test]
fn fuzz_mcap_indexed_chunk_record_length_oom() {
    let p = data("mcap-indexed-chunk-record-length-oom.mcap");
    let bytes = std::fs::read(&p).unwrap();
    let e = source::mcap::read_bytes(&bytes, &ReadOptions::default()).unwrap_err();
    assert!(e.to_string().contains("length exceeds limit"), "{e}");
    // Salvage: the chunk is listed as lost, nothing invented.
    if let Ok(log) = source::mcap::read_bytes(&bytes, &salvage()) {
        assert!(log.series.iter().all(|s| s.is_empty()), "values from a damaged chunk");
    }
    let out = bin().arg("info").arg(&p).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(stderr.contains("mcap-indexed-chunk-record-length-oom.mcap") && !stderr.contains("panicked"), "{stderr}");
}

/// `mcap_read`, linear scan: an attachment record (opcode 0x09) whose body
/// ends inside its header. `mcap::parse_record` slices
/// `body[header_len..body.len() - 4]` unchecked and panicked ("slice index
/// starts at 34 but ends at 33"). Now our `parse_record` wrapper refuses it
/// as a torn record.
#[test]
fn fuzz_mcap_short_attachment() {
    assert_corrupt_mcap("mcap-short-attachment.mcap");
}

/// `table_read`: a Parquet file (one of the seeds, a 4-byte integer in the
/// footer changed) whose row group claims bytes 4..4351 of a 4 309-byte
/// file. polars' scan sliced the mapped file with `get_unchecked`: undefined
/// behaviour, a non-unwinding abort with UB checks on, so `catch_unwind`
/// could not help. Now `check_parquet_ranges` (src/source/table.rs) refuses
/// the footer before polars scans.
#[test]
fn fuzz_parquet_row_group_beyond_eof() {
    let name = "parquet-row-group-beyond-eof.parquet";
    let p = data(name);
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains(name) && e.contains("row group 0 points at bytes 4..4351 of a 4309-byte file"), "{e}");
    let out = bin().arg("info").arg(&p).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(stderr.contains(name) && !stderr.contains("panicked"), "{stderr}");
}

/// `table_read`: a Parquet footer with a malformed thrift boolean in a
/// column's statistics. polars' footer decoder panicked ("thrift bool
/// field", an `expect`). Now the footer is walked first
/// (`check_parquet_footer`), and polars runs under `no_panic` (a panic on
/// the reading thread becomes an error): one error line, no panic message.
#[test]
fn fuzz_parquet_bad_thrift_bool() {
    let name = "parquet-bad-thrift-bool.parquet";
    let p = data(name);
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains(name) && e.contains("corrupt Parquet"), "{e}");
    let out = bin().arg("info").arg(&p).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(stderr.contains(name) && !stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}

/// `table_read`: a Parquet footer whose thrift list declares ~10^9
/// elements. polars' footer decoder reserved them up front ("memory
/// allocation of 39171132992 bytes failed", abort: not a panic, so
/// `catch_unwind` cannot help). Now `check_parquet_footer` walks the
/// footer's thrift first and refuses sizes beyond the bytes left.
#[test]
fn fuzz_parquet_huge_thrift_list() {
    let name = "parquet-huge-thrift-list.parquet";
    let p = data(name);
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains(name) && e.contains("corrupt Parquet: footer thrift is malformed at byte 7 of 839"), "{e}");
    let out = bin().arg("info").arg(&p).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(stderr.contains(name) && !stderr.contains("panicked"), "{stderr}");
}

/// `table_read`: a Parquet page whose dictionary indices do not match the
/// row count. polars-parquet asserts (`assert_eq!` in its dictionary
/// decoder) on an async worker thread and re-raises the panic on ours.
/// `no_panic` turns it into an error, and its hook keeps the worker's panic
/// text off stderr while a read runs: one error line, exit 2.
#[test]
fn fuzz_parquet_dictionary_assert_worker() {
    let name = "parquet-dictionary-assert-worker.parquet";
    let p = data(name);
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains(name) && e.contains("corrupt Parquet file: polars could not decode it"), "{e}");
    let out = bin().arg("info").arg(&p).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}

/// `table_read`, the 30-minute run: a page whose validity bitmap is shorter
/// than its values. polars-arrow asserts (`offset + length <= self.length`
/// in `Bitmap::sliced`) on an async worker thread. The reader returns the
/// error; under libFuzzer the worker's panic aborts first (libfuzzer-sys's
/// hook), which is how the run found it. The CLI: one error line, exit 2.
#[test]
fn fuzz_parquet_bitmap_slice_assert_worker() {
    let name = "parquet-bitmap-slice-assert-worker.parquet";
    let p = data(name);
    let e = source::read(&p, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.contains(name) && e.contains("corrupt Parquet file"), "{e}");
    let out = bin().arg("info").arg(&p).assert().code(2);
    let stderr = String::from_utf8_lossy(&out.get_output().stderr).to_string();
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
}
