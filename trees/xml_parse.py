"""Safe, line-numbered parsing of tree files (the untrusted edge).

``defusedxml``'s expat reader refuses DTDs, entity declarations and external references, so
no "billion laughs" or XXE; file size and nesting depth are bounded too. Every element keeps
the file and line it came from, for errors a person can act on.
"""

from __future__ import annotations

import xml.sax
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.handler import ContentHandler
from xml.sax.xmlreader import Locator

import defusedxml.sax
from defusedxml import DefusedXmlException

from base.errors import TreeFileError

MAX_FILE_BYTES = 4_000_000
MAX_DEPTH = 200


@dataclass
class XmlElement:
    tag: str
    attrs: dict[str, str]
    file: str
    line: int
    children: list[XmlElement] = field(default_factory=list)
    text: str = ""

    def child_elements(self, tag: str) -> list[XmlElement]:
        return [c for c in self.children if c.tag == tag]


class _Builder(ContentHandler):
    def __init__(self, file: str) -> None:
        super().__init__()
        self.file = file
        self.stack: list[XmlElement] = []
        self.root: XmlElement | None = None
        self.locator: Locator | None = None

    def setDocumentLocator(self, locator: Locator) -> None:
        self.locator = locator

    def line(self) -> int:
        line = self.locator.getLineNumber() if self.locator is not None else None
        return line or 0

    def startElement(self, name: str, attrs: xml.sax.xmlreader.AttributesImpl) -> None:
        if len(self.stack) >= MAX_DEPTH:
            raise TreeFileError(
                f"elements nest deeper than {MAX_DEPTH} levels", file=self.file, line=self.line()
            )
        element = XmlElement(name, {k: attrs[k] for k in attrs.getNames()}, self.file, self.line())
        if self.stack:
            self.stack[-1].children.append(element)
        else:
            self.root = element
        self.stack.append(element)

    def endElement(self, name: str) -> None:
        self.stack.pop()

    def characters(self, content: str) -> None:
        if self.stack:
            self.stack[-1].text += content


def parse_xml(data: bytes | str, file: str) -> XmlElement:
    """Parse XML text into ``XmlElement``s, refusing DTDs/entities; errors name file:line."""
    raw = data.encode("utf-8") if isinstance(data, str) else data
    if len(raw) > MAX_FILE_BYTES:
        raise TreeFileError(
            f"file is {len(raw)} bytes; tree files are limited to {MAX_FILE_BYTES} bytes", file=file
        )
    builder = _Builder(file)
    try:
        defusedxml.sax.parseString(
            raw, builder, forbid_dtd=True, forbid_entities=True, forbid_external=True
        )
    except xml.sax.SAXParseException as exc:
        raise TreeFileError(
            f"not well-formed XML: {exc.getMessage()}", file=file, line=exc.getLineNumber()
        ) from None
    except DefusedXmlException as exc:
        raise TreeFileError(
            f"refused: {exc} (DTDs, entity declarations and external "
            "references are not allowed in tree files)",
            file=file,
            line=builder.line() or None,
        ) from None
    if builder.root is None:
        raise TreeFileError("empty document", file=file)
    return builder.root


def read_xml(path: Path) -> XmlElement:
    """Read and parse a tree file (missing / unreadable files are a ``TreeFileError``)."""
    try:
        if path.exists() and not path.is_dir() and not path.is_file():  # a FIFO, a device
            raise TreeFileError("is not a regular file", file=path)
        with open(path, "rb") as fh:  # at most one byte over the limit
            data = fh.read(MAX_FILE_BYTES + 1)
        if len(data) > MAX_FILE_BYTES:
            raise TreeFileError(
                f"file is over {MAX_FILE_BYTES} bytes; tree files are limited to that", file=path
            )
    except FileNotFoundError:
        raise TreeFileError("no such file", file=path) from None
    except IsADirectoryError:
        raise TreeFileError("is a directory, not a tree file", file=path) from None
    except OSError as exc:
        raise TreeFileError(f"cannot read: {exc.strerror}", file=path) from None
    return parse_xml(data, str(path))
