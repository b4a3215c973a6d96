"""UPPAAL 5 model export, language front end (syntax/type checker), verifyta backend, output parsers."""
