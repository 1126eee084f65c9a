"""An interactive stepper over an episode's messages, in the terminal (works over SSH).

The cursor moves over every message in log-time order; at the cursor it prints the
message, decoded, with long byte fields summarised. Commands are read line by line, so a
script can drive it too (``printf 'n 5\\nq\\n' | reel debug EP --step``).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TextIO

from google.protobuf import text_format
from google.protobuf.message import Message

from roboreel.schemas.registry import topic_matches

from ..episode_reader import EpisodeReader, RawMessage
from ..frames import IMAGE_TYPES

HELP = """commands:
  n [K]        next message (or K messages)
  p [K]        previous message (or K)
  j N          jump to message N (0 is the first)
  s SECONDS    seek to the first message at or after SECONDS from the start
  t TOPIC      next message on TOPIC (a topic name or pattern with * and **)
  l            the latest message of every topic at the cursor
  h            this help
  q            quit"""
#: Bytes fields longer than this are shown by their length only.
SHOWN_BYTES = 32


def describe(message: Message) -> str:
    """The message as protobuf text, with image payloads and other long bytes replaced by their size."""
    shown = type(message)()
    shown.CopyFrom(message)
    _shorten(shown)
    return text_format.MessageToString(shown, as_utf8=True).rstrip() or "(empty)"


def _shorten(message: Message) -> None:
    for field, value in message.ListFields():
        if field.type == field.TYPE_BYTES and not field.is_repeated and len(value) > SHOWN_BYTES:
            setattr(message, field.name, f"<{len(value):,} bytes>".encode())
        elif field.type == field.TYPE_MESSAGE and not field.is_repeated:
            _shorten(value)
        elif field.type == field.TYPE_MESSAGE and not field.message_type.GetOptions().map_entry:
            for item in value:
                _shorten(item)


class Stepper:
    def __init__(self, reader: EpisodeReader) -> None:
        self.reader = reader
        self.records: list[RawMessage] = list(reader.iter_raw())
        if not self.records:
            raise ValueError(f"{reader.path} has no messages to step through")
        self.start = self.records[0].log_time
        self.index = 0

    def show(self, out: TextIO, index: int | None = None) -> None:
        raw = self.records[self.index if index is None else index]
        at = (raw.log_time - self.start) / 1e9
        where = index if index is not None else self.index
        out.write(f"[{where}/{len(self.records) - 1}] +{at:.3f} s  {raw.topic}  ({raw.type_name})\n")
        try:
            text = describe(self.reader.decode(raw))
        except Exception as exc:  # a foreign or damaged message: say so and keep stepping
            text = f"(not decoded: {exc})"
        out.write("  " + text.replace("\n", "\n  ") + "\n")

    def latest(self, out: TextIO) -> None:
        seen: dict[str, int] = {}
        for i in range(self.index + 1):
            seen[self.records[i].topic] = i
        for topic in sorted(seen):
            if self.records[seen[topic]].type_name in IMAGE_TYPES:
                out.write(f"{topic}: image at [{seen[topic]}]\n")
            else:
                self.show(out, seen[topic])

    def run(self, commands: Iterable[str], out: TextIO) -> None:
        out.write(f"{self.reader.path}: {len(self.records):,} messages; h for help\n")
        self.show(out)
        for line in commands:
            words = line.split()
            if not words:
                continue
            try:
                if not self._do(words, out):
                    return
            except ValueError as exc:
                out.write(f"{exc}; h for help\n")

    def _do(self, words: list[str], out: TextIO) -> bool:
        command, args = words[0], words[1:]
        last = len(self.records) - 1
        if command == "q":
            return False
        if command == "h":
            out.write(HELP + "\n")
            return True
        if command == "l":
            self.latest(out)
            return True
        if command in ("n", "p"):
            k = int(args[0]) if args else 1
            self.index = min(last, max(0, self.index + (k if command == "n" else -k)))
        elif command == "j":
            self.index = min(last, max(0, int(args[0])))
        elif command == "s":
            target = self.start + round(float(args[0]) * 1e9)  # int: ns since 1970 overflow a float's precision
            self.index = next((i for i, r in enumerate(self.records) if r.log_time >= target), last)
        elif command == "t":
            found = next(
                (i for i in range(self.index + 1, last + 1) if topic_matches(args[0], self.records[i].topic)), None
            )
            if found is None:
                out.write(f"no message on {args[0]} after the cursor\n")
                return True
            self.index = found
        else:
            raise ValueError(f"unknown command {command!r}")
        self.show(out)
        return True
