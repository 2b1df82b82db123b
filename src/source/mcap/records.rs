//! Records out of the mcap crate with the guards it lacks: a record length
//! limit inside chunks and a checked attachment length (both found by
//! fuzzing), for the indexed read and the linear scan alike.

/// `mcap::parse_record`, except that an attachment too short for its own
/// header, length and CRC is an error: the crate slices
/// `body[header_len..body.len() - 4]` unchecked and panicked (found by
/// fuzzing; `tests/it/source/fuzz_inputs.rs`).
pub(super) fn parse_record(opcode: u8, body: &[u8]) -> ::mcap::McapResult<::mcap::records::Record<'_>> {
    if opcode == ::mcap::records::op::ATTACHMENT {
        // log_time, create_time, name, media_type, data length; CRC after the data.
        let str_end = |at: usize| -> Option<usize> {
            let len = u32::from_le_bytes(body.get(at..at.checked_add(4)?)?.try_into().ok()?);
            at.checked_add(4)?.checked_add(usize::try_from(len).ok()?)
        };
        let header_len = str_end(16).and_then(str_end).and_then(|e| e.checked_add(8));
        if header_len.and_then(|h| h.checked_add(4)).is_none_or(|min| body.len() < min) {
            return Err(::mcap::McapError::UnexpectedEof);
        }
    }
    ::mcap::parse_record(opcode, body)
}

/// Longest record accepted: the file's size, or 256 MiB for small files (a
/// record inside a compressed chunk may be longer than the chunk). The mcap
/// crate's chunk readers (`read::ChunkReader`, `Summary::stream_chunk`)
/// trust the 64-bit length of a record inside a chunk and reserve that much
/// memory before decompressing it: one damaged byte asked for terabytes and
/// aborted the process (found by fuzzing; `tests/it/source/fuzz_inputs.rs`).
pub(super) fn record_limit(buf: &[u8]) -> usize {
    buf.len().max(256 << 20)
}

/// The records of one chunk (header and compressed bytes, possibly torn),
/// like `mcap::read::ChunkReader` (uncompressed CRC checked at the end) but
/// with a record length limit: a longer record is `McapError::RecordTooLarge`.
pub(super) fn bounded_chunk<'a>(
    header: ::mcap::records::ChunkHeader,
    data: &'a [u8],
    limit: usize,
) -> ::mcap::McapResult<BoundedRecords<'a>> {
    // The chunk again as a record for the sans-io reader, which applies its
    // record length limit inside chunks too. A torn chunk's compressed size
    // is cut to the bytes there are.
    let compressed = header.compressed_size.min(data.len() as u64);
    let mut head = Vec::with_capacity(9 + 40 + header.compression.len());
    let compression_len = u32::try_from(header.compression.len()).map_err(|_| ::mcap::McapError::BadIndex)?;
    let body_len = 8 + 8 + 8 + 4 + 4 + u64::from(compression_len) + 8 + compressed;
    head.push(::mcap::records::op::CHUNK);
    head.extend_from_slice(&body_len.to_le_bytes());
    head.extend_from_slice(&header.message_start_time.to_le_bytes());
    head.extend_from_slice(&header.message_end_time.to_le_bytes());
    head.extend_from_slice(&header.uncompressed_size.to_le_bytes());
    head.extend_from_slice(&header.uncompressed_crc.to_le_bytes());
    head.extend_from_slice(&compression_len.to_le_bytes());
    head.extend_from_slice(header.compression.as_bytes());
    head.extend_from_slice(&compressed.to_le_bytes());
    let options = ::mcap::sans_io::LinearReaderOptions::default()
        .with_record_length_limit(limit)
        .with_skip_start_magic(true)
        .with_skip_end_magic(true)
        .with_validate_chunk_crcs(true);
    Ok(BoundedRecords {
        reader: ::mcap::sans_io::LinearReader::new_with_options(options),
        head,
        head_pos: 0,
        rest: &data[..compressed as usize],
    })
}

/// Records out of the mcap crate's sans-io reader, fed `head` then `rest`.
pub(super) struct BoundedRecords<'a> {
    pub(super) reader: ::mcap::sans_io::LinearReader,
    head: Vec<u8>,
    head_pos: usize,
    pub(super) rest: &'a [u8],
}

impl BoundedRecords<'_> {
    /// Feed the reader its next bytes.
    fn feed(&mut self, need: usize) {
        if self.head_pos < self.head.len() {
            let n = need.min(self.head.len() - self.head_pos);
            self.reader.insert(n).copy_from_slice(&self.head[self.head_pos..self.head_pos + n]);
            self.reader.notify_read(n);
            self.head_pos += n;
        } else {
            let n = need.min(self.rest.len());
            self.reader.insert(n).copy_from_slice(&self.rest[..n]);
            self.reader.notify_read(n);
            self.rest = &self.rest[n..];
        }
    }

    /// Every record, borrowed from the reader's buffer (the iterator must
    /// copy each one out); stops at the first error, `f`'s or the reader's.
    pub(super) fn visit(mut self, mut f: impl FnMut(u8, &[u8]) -> ::mcap::McapResult<()>) -> ::mcap::McapResult<()> {
        loop {
            let need = match self.reader.next_event() {
                None => return Ok(()),
                Some(Ok(::mcap::sans_io::LinearReadEvent::ReadRequest(need))) => need,
                Some(Ok(::mcap::sans_io::LinearReadEvent::Record { data, opcode })) => {
                    f(opcode, data)?;
                    continue;
                }
                Some(Err(e)) => return Err(e),
            };
            self.feed(need);
        }
    }
}

impl Iterator for BoundedRecords<'_> {
    type Item = ::mcap::McapResult<::mcap::records::Record<'static>>;

    fn next(&mut self) -> Option<Self::Item> {
        while let Some(event) = self.reader.next_event() {
            match event {
                Ok(::mcap::sans_io::LinearReadEvent::ReadRequest(need)) => self.feed(need),
                Ok(::mcap::sans_io::LinearReadEvent::Record { data, opcode }) => {
                    return Some(parse_record(opcode, data).map(::mcap::records::Record::into_owned));
                }
                Err(e) => return Some(Err(e)),
            }
        }
        None
    }
}
