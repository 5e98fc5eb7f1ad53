"""Printing the report's HTML to PDF through headless Chromium (Debian package ``chromium``)."""
from __future__ import annotations

import pathlib
import shutil
import subprocess
import tempfile

#: the executables tried, in order
CHROMIUM_NAMES = ("chromium", "chromium-browser")
#: flags for a headless run that reaches no network and leaves no profile behind
HEADLESS_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--disable-extensions", "--mute-audio",
                  "--disable-dev-shm-usage"]


class PdfError(RuntimeError):
    """Chromium missing or failing; the message is one line for the user."""


def chromium() -> str:
    """The Chromium executable, or PdfError naming the Debian package."""
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    raise PdfError("--pdf needs headless Chromium, which is not installed: install the Debian package "
                   "'chromium' (apt-get install chromium)")


def print_pdf(html_path, pdf_path, timeout_s: float = 180.0) -> pathlib.Path:
    """Print ``html_path`` (a local file) to ``pdf_path`` with Chromium's print-to-PDF (A4, the
    page size of the report's CSS, no header or footer). PdfError if it fails."""
    exe = chromium()
    html_path, pdf_path = pathlib.Path(html_path).resolve(), pathlib.Path(pdf_path).resolve()
    pdf_path.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="railvib-chromium-") as profile:
        cmd = [exe, *HEADLESS_FLAGS, f"--user-data-dir={profile}", "--no-pdf-header-footer",
               f"--print-to-pdf={pdf_path}", html_path.as_uri()]
        try:
            out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise PdfError(f"{exe}: printing {html_path.name} to PDF took longer than {timeout_s:g} s") from None
    if not pdf_path.is_file() or pdf_path.read_bytes()[:4] != b"%PDF":
        last = (out.stderr.strip().splitlines() or ["no output"])[-1]
        raise PdfError(f"{exe}: no PDF written to {pdf_path} (exit code {out.returncode}: {last})")
    return pdf_path
