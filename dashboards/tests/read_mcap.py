"""An independent reader of tellegen recordings (the `mcap` Python package, no tellegen
code): prints a JSON summary of a file for the tests to check."""
import json
import sys
from collections import Counter

from mcap.reader import make_reader

with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    counts = Counter()
    encodings = {}
    first = {}
    for schema, channel, message in reader.iter_messages():
        name = schema.name if schema else ""
        counts[name] += 1
        encodings[name] = [schema.encoding if schema else "", channel.message_encoding]
        if name and name not in first:
            first[name] = json.loads(message.data)
            # the schema is a JSON schema of the message type
            assert json.loads(schema.data)["title"] == name.split(".", 1)[1]
    summary = reader.get_summary()
print(json.dumps({
    "counts": counts,
    "encodings": encodings,
    "first": first,
    "summary_messages": summary.statistics.message_count if summary and summary.statistics else None,
}))
