"""`python -m server`: the lab on http://127.0.0.1:8000 with its embedded defaults."""

from __future__ import annotations

import uvicorn

from server.app import create_app
from server.settings import Settings


def main() -> None:
    settings = Settings()
    uvicorn.run(create_app(settings), host=settings.host, port=settings.port, log_level="info")


if __name__ == "__main__":
    main()
