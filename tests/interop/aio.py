"""Async helpers the client tests share."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Callable
from typing import TypeVar

T = TypeVar("T")


async def first(stream: AsyncIterator[T], pred: Callable[[T], bool], timeout: float) -> T:
    """The first item of an async stream that satisfies pred, within timeout seconds."""

    async def scan() -> T:
        async for item in stream:
            if pred(item):
                return item
        raise AssertionError("stream ended")

    return await asyncio.wait_for(scan(), timeout)
