"""Side-by-side benchmark against HumanCompatibleAI's ``imitation`` MCE-IRL (docs/peers.md).

``export`` (our env) writes one demonstration file per case and reward draw;
``run_imitation.py`` (the peer's own env, ``.venv-peers``) runs imitation's MCE-IRL on them;
``compare`` (our env) runs our learners on the same files and writes ``docs/peers.md``.
"""
