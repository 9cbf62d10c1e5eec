//! Helpers shared by the tire-io integration tests.

/// An MCAP as another tool would write it (the mcap crate directly, not tire-io's recorder):
/// one JSON channel `topic` on a schema named `schema_name`, `messages` in order, each with its
/// index as sequence, log and publish time.
pub fn foreign_recording(schema_name: &str, topic: &str, messages: &[&str]) -> Vec<u8> {
    let mut out = std::io::Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new().create(&mut out).unwrap();
        let schema = w.add_schema(schema_name, "jsonschema", b"{}").unwrap();
        let ch = w
            .add_channel(schema, topic, "json", &Default::default())
            .unwrap();
        for (i, data) in messages.iter().enumerate() {
            w.write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id: ch,
                    sequence: i as u32,
                    log_time: i as u64,
                    publish_time: i as u64,
                },
                data.as_bytes(),
            )
            .unwrap();
        }
        w.finish().unwrap();
    }
    out.into_inner()
}
