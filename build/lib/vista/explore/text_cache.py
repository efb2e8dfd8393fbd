"""Text embeddings computed once and read back: the offline encoder pair without its text model.

    python -m vista.explore.text_cache build vista/explore/minilm_texts.json "find the ladder" ...
    encoder = CachedTextEncoder("vista/explore/minilm_texts.json", device="cuda:0")
    encoder.encode(["find the ladder"])       # the stored MiniLM embedding, unit norm

The label-text encoder embeds only fixed strings: the scene's label descriptions, the canonical
negatives and the queries. A machine without the 88 MB MiniLM package (the GPU image) runs the
same study from a cache of those embeddings built where the model is installed (`build`
embeds the label table, the negatives, every target's "find the <class>" and the given texts).
The text model is deterministic, so a cached embedding is the one the model would give (to
float32 rounding of the machine that built it). A text missing from the cache is an error naming
it and the command that adds it: the cache never guesses.

Select it with `text_cache=PATH` in the explore config (vista.explore.mapping builds the
encoder pair from it); the cache records the model it came from, checked against `encoder.text`.
"""

from __future__ import annotations

import argparse
import base64
import json
import pathlib
import sys

import numpy as np
import torch

from vista import device as vista_device
from vista.semantic.encoders import TextEncoder

__all__ = ["CachedTextEncoder", "build_cache", "default_texts", "main"]

FORMAT = "vista-text-embeddings"
DEFAULT_PATH = pathlib.Path(__file__).with_name("minilm_texts.json")


class CachedTextEncoder(TextEncoder):
    """A TextEncoder that reads embeddings from a cache file (module docstring).

    Args:
        path: the JSON cache written by `build_cache`.
        device: where embeddings are returned (default vista.device.default()).
    """

    def __init__(self, path=DEFAULT_PATH, *, device: str | None = None):
        self.path = pathlib.Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"text_cache: {self.path} does not exist; build it with "
                                    f"`python -m vista.explore.text_cache build {self.path}` where the text model is "
                                    "installed")
        try:
            document = json.loads(self.path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"text_cache: {self.path} is not valid JSON ({error})") from error
        if not isinstance(document, dict) or document.get("format") != FORMAT:
            raise ValueError(f"text_cache: {self.path} is not a text-embedding cache (format {FORMAT!r})")
        self.model = str(document.get("model"))
        self.name = self.model  # the text side it stands in for
        texts = document.get("texts")
        if not isinstance(texts, dict) or not texts:
            raise ValueError(f"text_cache: {self.path} holds no embeddings")
        self.device = vista_device.resolve(device)
        self._texts = list(texts)
        try:
            rows = [np.frombuffer(base64.b64decode(texts[t]), dtype="<f4") for t in self._texts]
            table = torch.from_numpy(np.stack(rows).astype(np.float32))
        except (ValueError, TypeError) as error:
            raise ValueError(f"text_cache: {self.path}: embeddings must be base64 float32 vectors of one length "
                             f"({error})") from error
        self._table = table.to(self.device)
        self._index = {t: i for i, t in enumerate(self._texts)}
        self.dim = int(table.shape[1])

    @property
    def texts(self) -> list[str]:
        return list(self._texts)

    def _encode(self, texts: list[str]) -> torch.Tensor:
        missing = [t for t in texts if t not in self._index]
        if missing:
            quoted = " ".join(json.dumps(t) for t in missing)
            raise ValueError(f"text_cache: {self.path} has no embedding of {missing}; add them with "
                             f"`python -m vista.explore.text_cache build {self.path} {quoted}` where the "
                             f"{self.model} model is installed")
        return self._table[torch.tensor([self._index[t] for t in texts], device=self.device)]


def default_texts() -> list[str]:
    """The label table's descriptions, the canonical negatives and 'find the <class>' of every class."""
    from vista.semantic.relevance import CANONICAL_NEGATIVES
    from vista.sim.labels import DEFAULT_LABELS
    from vista.sim.objects import OBJECTS

    descriptions = [DEFAULT_LABELS[i].description for i in sorted(DEFAULT_LABELS)]
    queries = [f"find the {name}" for name in OBJECTS]
    return list(dict.fromkeys([*descriptions, *CANONICAL_NEGATIVES, *OBJECTS, *queries]))


def build_cache(path, texts, *, text_encoder: TextEncoder | None = None, model: str = "minilm") -> dict:
    """Embed `texts` (plus those already in the file) with the text model and write the cache."""
    path = pathlib.Path(path)
    previous = {}
    if path.is_file():
        previous = json.loads(path.read_text()).get("texts", {})  # kept: re-embedded below
    wanted = list(dict.fromkeys([*previous, *texts]))
    if text_encoder is None:
        from vista.semantic import text_encoder as make

        text_encoder = make(model, device="cpu")
    embeddings = text_encoder.encode(wanted).cpu()
    document = {"format": FORMAT, "model": getattr(text_encoder, "name", model) or model,
                "encoding": "base64 float32 little-endian, unit norm",
                "texts": {t: base64.b64encode(e.numpy().astype("<f4").tobytes()).decode("ascii")
                          for t, e in zip(wanted, embeddings)}}
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ",\n".join(f"  {json.dumps(t)}: {json.dumps(v)}" for t, v in document["texts"].items())
    header = {k: v for k, v in document.items() if k != "texts"}
    path.write_text(json.dumps(header)[:-1] + ', "texts": {\n' + lines + "\n}}\n")
    return document


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m vista.explore.text_cache",
                                     description="Build a cache of text embeddings (label descriptions, negatives, "
                                                 "queries) for machines without the text model.")
    sub = parser.add_subparsers(dest="command", required=True)
    build = sub.add_parser("build", help="embed the default texts and TEXTS into PATH (kept entries stay)")
    build.add_argument("path")
    build.add_argument("texts", nargs="*", help="extra texts: queries and paraphrases")
    build.add_argument("--model", default="minilm", help="text encoder name (default minilm)")
    args = parser.parse_args(argv)
    document = build_cache(args.path, [*default_texts(), *args.texts], model=args.model)
    print(f"{args.path}: {len(document['texts'])} embeddings of {document['model']}", file=sys.stderr)


if __name__ == "__main__":
    main()
