SCOPES = ()
