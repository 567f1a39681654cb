"""What every stage shares and that belongs to none of them: the checks on numbers passed in, and
the helpers that make matplotlib figures without pyplot."""
