"""What the tests' studies share: the consent page's contact of a study whose links
are to open (a study without one opens none: study.participants.consent_contact)."""

LAB_CONTACT = "Dr A. Tester, a.tester@lab.example, ethics approval T-0001"
