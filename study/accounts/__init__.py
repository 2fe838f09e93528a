"""Experimenters' accounts: password hashes, the accounts themselves, their login
sessions and the audit log of what they do. No web code: the server's security
layer (server/webapp/security/) calls these."""
