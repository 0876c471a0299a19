"""Foundation-model layer: one client for text + images over heuristic / openai / anthropic / replay
backends, an sqlite answer cache, robust parsing with re-asks, prompt templates and transcripts.

Imports no simulation code.
"""

from dexforge.fm.backends.base import BackendOptions
from dexforge.fm.client import BackendSpec, Client, client_for_run, get_client, parse_spec
from dexforge.fm.errors import (
    FMAuthError,
    FMConfigError,
    FMConnectionError,
    FMError,
    FMParseError,
    FMPromptError,
    FMRateLimitError,
    FMResponseError,
    FMTimeoutError,
    FMTransientError,
    NoResponderError,
    ReplayMissError,
)
from dexforge.fm.parsing import ask_code, ask_json, ask_yaml, extract_code, extract_json, extract_yaml
from dexforge.fm.responders import RESPONDER_MODULES, RESPONDERS, register_responder
from dexforge.fm.retry import RetryPolicy
from dexforge.fm.templates import (
    PROMPTS,
    PromptTemplate,
    register_prompt_dir,
    register_prompt_file,
    render_prompt,
)
from dexforge.fm.types import FMRequest, Reply

__all__ = [
    "BackendOptions", "BackendSpec", "Client", "client_for_run", "get_client", "parse_spec",
    "FMAuthError", "FMConfigError", "FMConnectionError", "FMError", "FMParseError", "FMPromptError",
    "FMRateLimitError", "FMResponseError", "FMTimeoutError", "FMTransientError", "NoResponderError",
    "ReplayMissError", "ask_code", "ask_json", "ask_yaml", "extract_code", "extract_json", "extract_yaml",
    "RESPONDER_MODULES", "RESPONDERS", "register_responder", "RetryPolicy", "PROMPTS", "PromptTemplate",
    "register_prompt_dir", "register_prompt_file", "render_prompt", "FMRequest", "Reply",
]
