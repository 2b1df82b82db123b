// Shared checks of a successfully read log (what the readers promise:
// src/frame.rs `TagSeries`, `check_order`; src/source/mcap/).
use forensics::frame::RawLog;

/// Structure every reader promises: parallel columns of equal length,
/// strictly increasing times (duplicates and backwards steps are errors or,
/// with `sort`, removed), tags sorted and unique.
pub fn check_structure(log: &RawLog) {
    for s in &log.series {
        assert_eq!(s.t_ns.len(), s.value.len(), "{}: times vs values", s.tag);
        assert_eq!(s.t_ns.len(), s.quality.len(), "{}: times vs qualities", s.tag);
        assert!(s.t_ns.windows(2).all(|w| w[0] < w[1]), "{}: times not strictly increasing", s.tag);
    }
    assert!(log.series.windows(2).all(|w| w[0].tag < w[1].tag), "tags not sorted and unique");
}
