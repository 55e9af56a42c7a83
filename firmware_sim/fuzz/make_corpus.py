#!/usr/bin/env python3
"""Write the parser fuzzer's seed corpus from the protocol's byte vectors.

Usage: make_corpus.py VECTORS_JSON CORPUS_DIR. Each seed is one file named by the SHA-1 of its
bytes: every vector's request (or its hex bytes, or its chunks joined), every expected reply
as compact JSON, and all requests glued into one stream. Files in CORPUS_DIR that are not seeds
are removed, so the folder is exactly what the vectors give.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path


def seeds(vectors: list[dict[str, object]]) -> set[bytes]:
    out: set[bytes] = set()
    requests: list[bytes] = []
    for vector in vectors:
        if isinstance(vector.get("request"), str):
            requests.append(str(vector["request"]).encode("latin-1"))
        if isinstance(vector.get("request_hex"), str):
            requests.append(bytes.fromhex(str(vector["request_hex"])))
        chunks = vector.get("chunks")
        if isinstance(chunks, list):
            out.add("".join(str(c) for c in chunks).encode("latin-1"))
        replies = vector.get("replies")
        for reply in [vector.get("reply")] + (replies if isinstance(replies, list) else []):
            if reply is not None:
                out.add(json.dumps(reply, separators=(",", ":")).encode("ascii"))
    out.update(requests)
    out.add(b"".join(requests))
    out.discard(b"")
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print("usage: make_corpus.py VECTORS_JSON CORPUS_DIR", file=sys.stderr)
        return 2
    vectors = json.loads(Path(argv[1]).read_text())["vectors"]
    corpus = Path(argv[2])
    corpus.mkdir(parents=True, exist_ok=True)
    wanted = {hashlib.sha1(seed).hexdigest(): seed for seed in seeds(vectors)}
    for path in corpus.iterdir():
        if path.name not in wanted:
            path.unlink()
    for name, seed in wanted.items():
        (corpus / name).write_bytes(seed)
    print(f"make_corpus: {len(wanted)} seeds in {corpus}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
